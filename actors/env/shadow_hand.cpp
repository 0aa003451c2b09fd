// Shadow Hand E3M5 as RoboPianist uses it, generated from primitives. Every number is from the facts
// sheet (../shared/reference/robopianist-facts.md): kinematics, inertials and collision primitives
// §2.3 (right) and §2.4 (left), joints and actuators §2.1/§2.2, sites §2.6, forearm DOFs §2.1/§2.5.
#include <array>
#include <cmath>
#include <initializer_list>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "actors/env/hands.h"

namespace pianola::env {
namespace {

using V3 = std::array<double, 3>;
using Q4 = std::array<double, 4>;  // w x y z

struct Inertial {
  double mass;
  V3 pos;
  std::optional<Q4> quat;  // absent: principal axes = body axes
  V3 diag;
};

struct Range {
  double lo, hi;
};

// Inertials (§2.3; identical for both sides).
constexpr Inertial kForearmInertia{3, {0, 0, 0.09}, std::nullopt, {0.0138, 0.0138, 0.00744}};
constexpr Inertial kWristInertia{0.1, {0, 0, 0.029}, Q4{0.5, 0.5, 0.5, 0.5}, {6.4e-5, 4.38e-5, 3.5e-5}};
constexpr Inertial kPalmInertia{0.3, {0, 0, 0.035}, Q4{1, 0, 0, 1}, {5.287e-4, 3.581e-4, 1.91e-4}};
constexpr Inertial kKnuckleInertia{0.008, {0, 0, 0}, Q4{0.5, 0.5, -0.5, 0.5}, {3.2e-7, 2.6e-7, 2.6e-7}};
constexpr Inertial kProximalInertia{0.03, {0, 0, 0.0225}, Q4{1, 0, 0, 1}, {1e-5, 9.8e-6, 1.8e-6}};
constexpr Inertial kMiddleInertia{0.017, {0, 0, 0.0125}, Q4{1, 0, 0, 1}, {2.7e-6, 2.6e-6, 8.7e-7}};
constexpr Inertial kDistalInertia{0.013, {0, 0, 0.0130769}, Q4{1, 0, 0, 1}, {1.28092e-6, 1.12092e-6, 5.3e-7}};
constexpr Inertial kMetacarpalInertia{0.03, {0, 0, 0.04}, Q4{1, 0, 0, 1}, {1.638e-5, 1.45e-5, 4.272e-6}};
constexpr Inertial kThBaseInertia{0.01, {0, 0, 0}, std::nullopt, {1.6e-7, 1.6e-7, 1.6e-7}};
constexpr Inertial kThProximalInertia{0.04, {0, 0, 0.019}, std::nullopt, {1.36e-5, 1.36e-5, 3.13e-6}};
constexpr Inertial kThHubInertia{0.005, {0, 0, 0}, std::nullopt, {1e-6, 1e-6, 3e-7}};
constexpr Inertial kThMiddleInertia{0.02, {0, 0, 0.016}, std::nullopt, {5.1e-6, 5.1e-6, 1.21e-6}};
constexpr Inertial kThDistalInertia{0.017, {0, 0, 0.0145588}, Q4{1, 0, 0, 1}, {2.37794e-6, 2.27794e-6, 1e-6}};

constexpr double kFingerMass = kKnuckleInertia.mass + kProximalInertia.mass + kMiddleInertia.mass + kDistalInertia.mass;
constexpr double kThumbMass =
    kThBaseInertia.mass + kThProximalInertia.mass + kThHubInertia.mass + kThMiddleInertia.mass + kThDistalInertia.mass;
// 3.794 kg (§2.3).
constexpr double kHandMass = kForearmInertia.mass + kWristInertia.mass + kPalmInertia.mass + 4 * kFingerMass +
                             kMetacarpalInertia.mass + kThumbMass;

// Joint defaults (§2.2) and ranges (§2.1/§2.2; THJ2 narrowed by the reduced action space).
constexpr double kArmature = 0.0002;
constexpr double kFrictionLoss = 0.01;
constexpr double kFingerDamping = 0.05;
constexpr double kWristDamping = 0.5;
constexpr Range kWrj2{-0.523599, 0.174533};
constexpr Range kWrj1{-0.698132, 0.488692};
constexpr Range kThj4{0, 1.22173};
constexpr Range kThj3{-0.20944, 0.20944};
constexpr Range kThj2Reduced{0, 0.698132};
constexpr Range kJ4{-0.349066, 0.349066};
constexpr Range kJ3{-0.261799, 1.5708};
constexpr Range kJ2J1{0, 1.5708};
constexpr Range kJ0Ctrl{0, 3.1415};  // the coupled J1 + J2 tendon's actuator
constexpr Range kForearmTy{0, 0.06};

// Forearm slides (§2.1): position actuators kp 300 without a force limit, critically damped for the
// whole hand's mass: 2 sqrt((M + armature) kp) = 67.4762 N s/m.
constexpr double kForearmKp = 300;
double forearm_damping() { return 2 * std::sqrt((kHandMass + kArmature) * kForearmKp); }

// Fitted distal capsules (§2.6, approximate): radius, half-length, centre in the distal frame.
constexpr double kFingerTipRadius = 0.00665, kFingerTipHalf = 0.00867;
constexpr V3 kFingerTipCentre{0, 0.0003, 0.0170};
constexpr double kThumbTipRadius = 0.00814, kThumbTipHalf = 0.00885;
constexpr V3 kThumbTipCentre{0, 0.0011, 0.0187};
constexpr double kSiteRadius = 0.004;

// The forearm's collision mesh (forearm_collision.obj, 26,812 B; read from the MuJoCo repository's
// MJX test assets) is a 24-sided prism of circumradius 67.5 mm about forearm-local z, z in
// [0, 182.8] mm, with a flange ring reaching 74.8 mm radius between z 125.6 and 164.9 mm. MuJoCo
// collides with its convex hull; this cylinder reproduces the hull except the ring (up to 7.3 mm
// too small there).
constexpr double kForearmCylRadius = 0.0675;
constexpr double kForearmCylHalf = 0.0914;

std::string sizes(std::initializer_list<double> v) {
  std::string s;
  for (double x : v) s += (s.empty() ? "" : " ") + num(x);
  return s;
}

// Writes one hand's MJCF with the side's prefix on every name, and records the bodies in document
// order.
class HandWriter {
 public:
  explicit HandWriter(std::string prefix) : prefix_(std::move(prefix)) {}

  std::string name(const std::string& n) const { return prefix_ + n; }

  void open_body(const std::string& n, const V3& pos, const std::optional<Q4>& quat = std::nullopt,
                 const std::string& extra = "") {
    std::string s = "<body name=\"" + name(n) + "\" pos=\"" + vec3(pos[0], pos[1], pos[2]) + "\"";
    if (quat) s += " quat=\"" + vec4((*quat)[0], (*quat)[1], (*quat)[2], (*quat)[3]) + "\"";
    line(s + extra + ">");
    ++depth_;
    bodies_.push_back(name(n));
  }
  void close_body() {
    --depth_;
    line("</body>");
  }
  void inertial(const Inertial& in) {
    std::string s = "<inertial mass=\"" + num(in.mass) + "\" pos=\"" + vec3(in.pos[0], in.pos[1], in.pos[2]) + "\"";
    if (in.quat) s += " quat=\"" + vec4((*in.quat)[0], (*in.quat)[1], (*in.quat)[2], (*in.quat)[3]) + "\"";
    line(s + " diaginertia=\"" + vec3(in.diag[0], in.diag[1], in.diag[2]) + "\"/>");
    mass_ += in.mass;
  }
  void joint(const std::string& n, const char* type, const V3& axis, Range r, double damping) {
    line("<joint name=\"" + name(n) + "\" type=\"" + type + "\" axis=\"" + vec3(axis[0], axis[1], axis[2]) +
         "\" range=\"" + sizes({r.lo, r.hi}) + "\" damping=\"" + num(damping) + "\"/>");
  }
  void hinge(const std::string& n, const V3& axis, Range r, double damping = kFingerDamping) {
    joint(n, "hinge", axis, r, damping);
  }
  void geom(const char* type, const std::string& size, const V3& pos = {0, 0, 0},
            const std::optional<Q4>& quat = std::nullopt, const std::string& n = "") {
    std::string s = "<geom";
    if (!n.empty()) s += " name=\"" + name(n) + "\"";
    s += std::string(" type=\"") + type + "\" size=\"" + size + "\"";
    if (pos != V3{0, 0, 0}) s += " pos=\"" + vec3(pos[0], pos[1], pos[2]) + "\"";
    if (quat) s += " quat=\"" + vec4((*quat)[0], (*quat)[1], (*quat)[2], (*quat)[3]) + "\"";
    line(s + "/>");
  }
  void site(const std::string& n, const V3& pos) {
    line("<site name=\"" + name(n) + "\" type=\"sphere\" size=\"" + num(kSiteRadius) + "\" pos=\"" +
         vec3(pos[0], pos[1], pos[2]) + "\" group=\"4\"/>");
  }

  const std::string& xml() const { return xml_; }
  const std::vector<std::string>& bodies() const { return bodies_; }
  double mass() const { return mass_; }
  int depth() const { return depth_; }

 private:
  void line(const std::string& s) { xml_ += std::string(2 * static_cast<size_t>(depth_), ' ') + s + "\n"; }

  std::string prefix_;
  std::string xml_;
  std::vector<std::string> bodies_;
  double mass_ = 0;
  int depth_ = 0;
};

// Knuckle, proximal, middle and distal of FF/MF/RF/LF (§2.3), `f` = "ff", "mf", "rf" or "lf".
void write_finger(HandWriter& w, const std::string& f, const V3& knuckle_pos, const V3& j4_axis) {
  std::string upper;
  for (char c : f) upper += static_cast<char>(c - 'a' + 'A');
  w.open_body(f + "knuckle", knuckle_pos);
  w.inertial(kKnuckleInertia);
  w.hinge(upper + "J4", j4_axis, kJ4);
  w.geom("cylinder", sizes({0.009, 0.009}), {0, 0, 0}, Q4{1, 0, 1, 0});
  w.open_body(f + "proximal", {0, 0, 0});
  w.inertial(kProximalInertia);
  w.hinge(upper + "J3", {1, 0, 0}, kJ3);
  w.geom("capsule", sizes({0.009, 0.02}), {0, 0, 0.025});
  w.open_body(f + "middle", {0, 0, 0.045});
  w.inertial(kMiddleInertia);
  w.hinge(upper + "J2", {1, 0, 0}, kJ2J1);
  w.geom("capsule", sizes({0.009, 0.0125}), {0, 0, 0.0125});
  w.open_body(f + "distal", {0, 0, 0.025});
  w.inertial(kDistalInertia);
  w.hinge(upper + "J1", {1, 0, 0}, kJ2J1);
  w.geom("capsule", sizes({kFingerTipRadius, kFingerTipHalf}), kFingerTipCentre, std::nullopt, f + "distal_collision");
  w.site(f + "distal_site", {0, 0, 0.026});
  w.close_body();
  w.close_body();
  w.close_body();
  w.close_body();
}

struct ActuatorSpec {
  std::string name;    // without prefix, e.g. "A_FFJ0"
  std::string target;  // joint or tendon, without prefix
  bool tendon;
  double kp;
  Range ctrl;
  std::optional<double> force;  // symmetric force limit; absent: unlimited
};

}  // namespace

HandModel build_shadow_e3m5(Side side, const HandPlacement& placement) {
  const bool left = side == Side::kLeft;
  const double sx = left ? -1 : 1;  // the left hand negates palm-frame x (§2.4)
  const std::string prefix = side_prefix(side);
  const std::string cls = prefix + "shadow_e3m5";
  HandWriter w(prefix);

  // --- Bodies, joints, collision geoms, sites (§2.3 right; §2.4 lists what the left changes).
  w.open_body("forearm", {placement.pos[0], placement.pos[1], placement.pos[2]},
              Q4{placement.quat[0], placement.quat[1], placement.quat[2], placement.quat[3]},
              " childclass=\"" + cls + "\"");
  w.inertial(kForearmInertia);
  w.joint("forearm_tx", "slide", {-1, 0, 0}, {placement.tx_range[0], placement.tx_range[1]}, forearm_damping());
  w.joint("forearm_ty", "slide", {0, 0, 1}, kForearmTy, forearm_damping());
  w.geom("cylinder", sizes({kForearmCylRadius, kForearmCylHalf}), {0, 0, kForearmCylHalf}, std::nullopt,
         "forearm_collision");
  w.geom("box", sizes({0.035, 0.035, 0.035}), {0, -0.01, 0.181}, Q4{0.924909, 0, 0.380188, 0}, "forearm_box");

  w.open_body("wrist", {0, -0.01, 0.21301});
  w.inertial(kWristInertia);
  w.hinge("WRJ2", left ? V3{0, -1, 0} : V3{0, 1, 0}, kWrj2, kWristDamping);
  w.geom("cylinder", sizes({0.0135, 0.015}), {0, 0, 0}, Q4{0.499998, 0.5, 0.5, -0.500002});
  w.geom("cylinder", sizes({0.011, 0.005}), {sx * -0.026, 0, 0.034}, Q4{1, 0, 1, 0});
  w.geom("cylinder", sizes({0.011, 0.005}), {sx * 0.031, 0, 0.034}, Q4{1, 0, 1, 0});
  w.geom("box", sizes({0.0135, 0.009, 0.005}), {sx * -0.021, 0, 0.011},
         left ? Q4{-0.923879, 0, 0.382684, 0} : Q4{0.923879, 0, 0.382684, 0});
  w.geom("box", sizes({0.0135, 0.009, 0.005}), {sx * 0.026, 0, 0.01},
         left ? Q4{-0.923879, 0, -0.382684, 0} : Q4{0.923879, 0, -0.382684, 0});

  w.open_body("palm", {0, 0, 0.034});
  w.inertial(kPalmInertia);
  w.hinge("WRJ1", {1, 0, 0}, kWrj1, kWristDamping);
  w.geom("box", sizes({0.031, 0.0035, 0.049}), {sx * 0.011, 0.0085, 0.038});
  w.geom("box", sizes({0.018, 0.0085, 0.049}), {sx * -0.002, -0.0035, 0.038});
  w.geom("box", sizes({0.013, 0.0085, 0.005}), {sx * 0.029, -0.0035, 0.082});
  w.geom("box", sizes({0.013, 0.007, 0.009}), {sx * 0.0265, -0.001, 0.07},
         Q4{0.987241, 0.0990545, 0.0124467, left ? -0.124052 : 0.124052});
  w.geom("box", sizes({0.0105, 0.0135, left ? 0.0112 : 0.012}), {sx * 0.0315, -0.0085, 0.001});
  w.geom("box", sizes({0.011, 0.0025, 0.015}), {sx * 0.0125, -0.015, 0.004},
         left ? Q4{-0.971338, 0, 0, -0.237703} : Q4{0.971338, 0, 0, -0.237703});
  w.geom("box", sizes({0.009, 0.012, 0.002}), {sx * 0.011, 0, 0.089});
  w.geom("box", sizes({0.01, 0.012, 0.02}), {sx * -0.03, 0, 0.009});

  // J4 (abduction) axes: right FF/MF (0,-1,0), RF/LF (0,1,0); the left hand swaps them.
  const V3 j4_minus{0, -1, 0}, j4_plus{0, 1, 0};
  write_finger(w, "ff", {sx * 0.033, 0, 0.095}, left ? j4_plus : j4_minus);
  write_finger(w, "mf", {sx * 0.011, 0, 0.099}, left ? j4_plus : j4_minus);
  write_finger(w, "rf", {sx * -0.011, 0, 0.095}, left ? j4_minus : j4_plus);

  // Little-finger metacarpal: LFJ5 removed (rigid at 0).
  w.open_body("lfmetacarpal", {sx * -0.033, 0, 0.02071});
  w.inertial(kMetacarpalInertia);
  w.geom("box", sizes({0.011, 0.012, 0.025}), {sx * 0.002, 0, 0.033});
  write_finger(w, "lf", {0, 0, 0.06579}, left ? j4_minus : j4_plus);
  w.close_body();

  // Thumb: THJ5 (thbase) and THJ1 (thdistal) removed (rigid at 0); THJ2 narrowed to [0, 0.698132].
  w.open_body("thbase", {sx * 0.034, -0.00858, 0.029},
              left ? Q4{0, -0.382683, 0, 0.92388} : Q4{0.92388, 0, 0.382683, 0});
  w.inertial(kThBaseInertia);
  w.geom("sphere", sizes({0.013}));
  w.open_body("thproximal", {0, 0, 0});
  w.inertial(kThProximalInertia);
  w.hinge("THJ4", {sx, 0, 0}, kThj4);
  w.geom("capsule", sizes({0.0105, 0.009}), {0, 0, 0.02});
  w.open_body("thhub", {0, 0, 0.038});
  w.inertial(kThHubInertia);
  w.hinge("THJ3", {sx, 0, 0}, kThj3);
  w.geom("sphere", sizes({0.011}));
  w.open_body("thmiddle", {0, 0, 0});
  w.inertial(kThMiddleInertia);
  w.hinge("THJ2", {0, -1, 0}, kThj2Reduced);
  w.geom("capsule", sizes({0.009, 0.009}), {0, 0, 0.012});
  w.geom("sphere", sizes({0.01}), {0, 0, 0.03});
  w.open_body("thdistal", {0, 0, 0.032}, Q4{1, 0, 0, -1});  // same frame in both hands (§2.4)
  w.inertial(kThDistalInertia);
  w.geom("capsule", sizes({kThumbTipRadius, kThumbTipHalf}), kThumbTipCentre, std::nullopt, "thdistal_collision");
  w.site("thdistal_site", {0, 0, 0.0275});
  for (int i = 0; i < 5; ++i) w.close_body();  // thdistal .. thbase

  w.close_body();  // palm
  w.close_body();  // wrist
  w.close_body();  // forearm
  PIANOLA_CHECK(w.depth() == 0, "unbalanced bodies in the Shadow hand writer");
  PIANOLA_CHECK(w.bodies().size() == 25, "the Shadow hand has 25 bodies");
  PIANOLA_CHECK(std::abs(w.mass() - kHandMass) < 1e-12, "hand mass differs from the inertial table");

  HandModel out;
  MjcfParts& p = out.parts;
  p.worldbody = w.xml();

  // Class defaults (Menagerie right_hand/left_hand + plastic_collision), prefixed so both hands
  // can share one model. Forearm actuators do not use the class: they stay force-unlimited.
  p.defaults = "<default class=\"" + cls + "\">\n" + "  <joint limited=\"true\" armature=\"" + num(kArmature) +
               "\" frictionloss=\"" + num(kFrictionLoss) + "\" damping=\"" + num(kFingerDamping) + "\"/>\n" +
               "  <geom contype=\"1\" conaffinity=\"1\" condim=\"3\" group=\"3\" friction=\"1 0.005 0.0001\"" +
               " solimp=\"0.5 0.99 0.0001\" solref=\"0.005 1\" rgba=\"0.16355 0.16355 0.16355 1\"/>\n" +
               "  <site group=\"4\"/>\n" +
               "  <position ctrllimited=\"true\" forcelimited=\"true\" forcerange=\"-1 1\"/>\n" + "</default>\n";

  p.contact = "<exclude body1=\"" + w.name("wrist") + "\" body2=\"" + w.name("forearm") + "\"/>\n" +
              "<exclude body1=\"" + w.name("thproximal") + "\" body2=\"" + w.name("thmiddle") + "\"/>\n";

  for (const char* f : {"FF", "MF", "RF", "LF"}) {
    const std::string finger = f;
    p.tendons += "<fixed name=\"" + w.name(finger + "J0") + "\">\n" + "  <joint joint=\"" + w.name(finger + "J2") +
                 "\" coef=\"1\"/>\n" + "  <joint joint=\"" + w.name(finger + "J1") + "\" coef=\"1\"/>\n</fixed>\n";
  }

  // --- Actuators in action order (§2.1 table; Menagerie XML order, forearm last).
  std::vector<ActuatorSpec> acts = {
      {"A_WRJ2", "WRJ2", false, 10, kWrj2, 10},        {"A_WRJ1", "WRJ1", false, 8, kWrj1, 5},
      {"A_THJ4", "THJ4", false, 1, kThj4, 2},          {"A_THJ3", "THJ3", false, 0.5, kThj3, 1},
      {"A_THJ2", "THJ2", false, 1.5, kThj2Reduced, 1},
  };
  for (const char* f : {"FF", "MF", "RF", "LF"}) {
    const std::string finger = f;
    acts.push_back({"A_" + finger + "J4", finger + "J4", false, 1, kJ4, 1});
    acts.push_back({"A_" + finger + "J3", finger + "J3", false, 1, kJ3, 1});
    acts.push_back({"A_" + finger + "J0", finger + "J0", true, 0.5, kJ0Ctrl, 1});
  }
  acts.push_back(
      {"forearm_tx", "forearm_tx", false, kForearmKp, {placement.tx_range[0], placement.tx_range[1]}, std::nullopt});
  acts.push_back({"forearm_ty", "forearm_ty", false, kForearmKp, kForearmTy, std::nullopt});

  HandLayout& layout = out.layout;
  for (const ActuatorSpec& a : acts) {
    const std::string n = w.name(a.name);
    std::string s = "<position name=\"" + n + "\"";
    if (a.force) s += " class=\"" + cls + "\"";
    s += std::string(a.tendon ? " tendon=\"" : " joint=\"") + w.name(a.target) + "\" kp=\"" + num(a.kp) +
         "\" ctrllimited=\"true\" ctrlrange=\"" + sizes({a.ctrl.lo, a.ctrl.hi}) + "\"";
    if (a.force) {
      s += " forcelimited=\"true\" forcerange=\"" + sizes({-*a.force, *a.force}) + "\"";
    } else {
      s += " forcelimited=\"false\"";
    }
    p.actuators += s + "/>\n";
    layout.actuators.push_back(n);
    layout.actuator_force_sensors.push_back(n + "_frc");
    layout.actuator_velocity_sensors.push_back(n + "_vel");
  }
  for (size_t i = 0; i < acts.size(); ++i) {
    p.sensors +=
        "<actuatorfrc name=\"" + layout.actuator_force_sensors[i] + "\" actuator=\"" + layout.actuators[i] + "\"/>\n";
  }
  for (size_t i = 0; i < acts.size(); ++i) {
    p.sensors += "<actuatorvel name=\"" + layout.actuator_velocity_sensors[i] + "\" actuator=\"" + layout.actuators[i] +
                 "\"/>\n";
  }

  // --- Observation order (§4.1): document order of the hand joints, forearm slides appended.
  for (const char* j :
       {"WRJ2", "WRJ1", "FFJ4", "FFJ3", "FFJ2", "FFJ1", "MFJ4", "MFJ3", "MFJ2", "MFJ1",       "RFJ4",      "RFJ3",
        "RFJ2", "RFJ1", "LFJ4", "LFJ3", "LFJ2", "LFJ1", "THJ4", "THJ3", "THJ2", "forearm_tx", "forearm_ty"}) {
    layout.observed_joints.push_back(w.name(j));
  }
  for (const char* s : {"thdistal_site", "ffdistal_site", "mfdistal_site", "rfdistal_site", "lfdistal_site"}) {
    layout.fingertip_sites.push_back(w.name(s));
  }
  layout.bodies = w.bodies();
  layout.forearm_body = w.name("forearm");
  return out;
}

}  // namespace pianola::env
