#include "actors/env/piano.h"

#include <cmath>
#include <string>

#include "common/status.h"

namespace pianola::env {
namespace {

constexpr double kWhiteLength = 0.15, kWhiteWidth = 0.0225, kWhiteHeight = 0.0225, kWhiteMass = 0.04;
constexpr double kBlackLength = 0.09, kBlackWidth = 0.01, kBlackHeight = 0.018, kBlackMass = 0.02;
constexpr double kSpacing = 0.001;
constexpr double kPitch = kWhiteWidth + kSpacing;             // 0.0235
constexpr double kLength = 52 * kWhiteWidth + 51 * kSpacing;  // 1.221
constexpr double kWhiteTravel = 0.01, kBlackTravel = 0.008;   // front-edge travel at the limit

// Index of `key` among the white keys (0..51) or, for a black key, of the white key to its right.
int white_index(int key) {
  int n = 0;
  for (int k = 0; k < key; ++k) n += is_black_key(k) ? 0 : 1;
  return n;
}

}  // namespace

KeyGeometry key_geometry(int key) {
  PIANOLA_CHECK(key >= 0 && key < kPianoKeys);
  KeyGeometry g;
  g.black = is_black_key(key);
  if (!g.black) {
    g.y = -kLength / 2 + kWhiteWidth / 2 + white_index(key) * kPitch;
    g.half_size[0] = kWhiteLength / 2, g.half_size[1] = kWhiteWidth / 2, g.half_size[2] = kWhiteHeight / 2;
    g.body_x = 0;
    g.body_z = kWhiteHeight / 2;
    g.mass = kWhiteMass;
    g.max_angle = std::atan(kWhiteTravel / kWhiteLength);
  } else {
    if (key == 1) {
      g.y = kWhiteWidth + (-kLength + kSpacing) / 2;  // the lone A#0
    } else {
      // Black keys sit at the left edge of the next white key (facts sheet §1.2: twin and triplet
      // groups both reduce to -L/2 + (white keys to the left) * pitch).
      g.y = -kLength / 2 + white_index(key) * kPitch;
    }
    g.half_size[0] = kBlackLength / 2, g.half_size[1] = kBlackWidth / 2, g.half_size[2] = kBlackHeight / 2;
    g.body_x = -kWhiteLength / 2 + kBlackLength / 2;      // back edges aligned: -0.03
    g.body_z = kWhiteHeight + 0.0125 - kBlackHeight / 2;  // top 12.5 mm above white: 0.026
    g.mass = kBlackMass;
    g.max_angle = std::atan(kBlackTravel / kBlackLength);
  }
  return g;
}

MjcfParts build_piano(double physics_dt) {
  MjcfParts p;
  p.defaults = "<default class=\"piano\">\n  <geom contype=\"0\" conaffinity=\"1\" solref=\"" + num(2 * physics_dt) +
               " 1\"/>\n  <site group=\"4\" rgba=\"1 0 0 1\"/>\n</default>\n";
  p.assets =
      "<material name=\"piano_white\" rgba=\"0.9 0.9 0.9 1\"/>\n"
      "<material name=\"piano_black\" rgba=\"0.1 0.1 0.1 1\"/>\n";
  std::string& w = p.worldbody;
  w += "<body name=\"piano\" childclass=\"piano\">\n";
  w += "  <body name=\"piano_base\" pos=\"" + vec3(-kWhiteLength / 2 - 0.05 - 0.002, 0, 0.02) + "\">\n";
  w += "    <geom name=\"piano_base_geom\" type=\"box\" size=\"" + vec3(0.05, kLength / 2, 0.02) +
       "\" rgba=\"0.15 0.15 0.15 1\"/>\n  </body>\n";
  for (int k = 0; k < kPianoKeys; ++k) {
    const KeyGeometry g = key_geometry(k);
    const std::string id = std::to_string(k);
    const std::string size = vec3(g.half_size[0], g.half_size[1], g.half_size[2]);
    w += "  <body name=\"piano_key_" + id + "\" pos=\"" + vec3(g.body_x, g.y, g.body_z) + "\">\n";
    w += "    <joint name=\"piano_key_joint_" + id + "\" type=\"hinge\" axis=\"0 1 0\" pos=\"" +
         vec3(-g.half_size[0], 0, 0) + "\" range=\"0 " + num(g.max_angle) + "\" stiffness=\"" + num(kKeyStiffness) +
         "\" springref=\"" + num(kKeySpringRef) + "\" damping=\"" + num(kKeyDamping) + "\" armature=\"" +
         num(kKeyArmature) + "\"/>\n";
    w += "    <geom name=\"piano_key_geom_" + id + "\" type=\"box\" size=\"" + size + "\" mass=\"" + num(g.mass) +
         "\" material=\"" + (g.black ? "piano_black" : "piano_white") + "\"/>\n";
    w += "    <site name=\"piano_key_site_" + id + "\" type=\"box\" size=\"" + size + "\"/>\n";
    w += "  </body>\n";
  }
  w += "</body>\n";
  return p;
}

}  // namespace pianola::env
