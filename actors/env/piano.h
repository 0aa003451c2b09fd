// The 88-key piano of the reference task, generated from primitives (facts sheet §1).
//
// World frame: the keyboard runs along +y (key 0 = A0 at y = -0.59925, key 87 = C8 at +0.59925),
// the player sits at +x, hinges are at the keys' back ends (x = -0.075), key tops at z = 0.0225
// (white) and 0.035 (black). Key k is MIDI pitch k + 21; bodies, joints, geoms and sites are emitted
// in key order, so key k is joint k and qpos index k of a model whose first bodies are the piano's.
#pragma once

#include "actors/env/mjcf.h"

namespace pianola::env {

inline constexpr int kPianoKeys = 88;

struct KeyGeometry {
  bool black = false;
  double y = 0;                     // centre along the keyboard, m
  double body_x = 0, body_z = 0;    // body position (the geom is centred on it)
  double half_size[3] = {0, 0, 0};  // box half-sizes x (length), y (width), z (height)
  double mass = 0;                  // kg
  double max_angle = 0;             // joint range upper limit, rad (fully pressed)
};

// Geometry of key k (0..87), exact formulas of the facts sheet §1.2.
KeyGeometry key_geometry(int key);

inline constexpr bool is_black_key(int key) {
  const int m = key % 12;  // key 0 is A: the pattern A A# B C C# D D# E F F# G G#
  return m == 1 || m == 4 || m == 6 || m == 9 || m == 11;
}

// Key-state conventions of the reference piano (facts sheet §1.4).
inline constexpr double kKeyActivationTolerance = 0.00872665;  // a key is "pressed" within 0.5 deg of its limit
inline constexpr double kKeySpringRef = -0.0174533;            // -1 deg: keys are pre-loaded upward
inline constexpr double kKeyStiffness = 2.0;                   // N m / rad
inline constexpr double kKeyDamping = 0.05;
inline constexpr double kKeyArmature = 0.001;
inline constexpr double kPianoHalfWidth = 0.6105;  // half of 52*0.0225 + 51*0.001

// The piano's MJCF: default class "piano" (contype 0, conaffinity 1, solref (2*physics_dt, 1)),
// materials, a base box and the 88 key bodies "piano_key_<k>" with hinge "piano_key_joint_<k>",
// geom "piano_key_geom_<k>" and site "piano_key_site_<k>".
MjcfParts build_piano(double physics_dt);

}  // namespace pianola::env
