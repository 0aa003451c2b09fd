// The hand registry and the generated Shadow Hand E3M5, checked against the facts sheet
// (../shared/reference/robopianist-facts.md §2.1-§2.6) in a two-hand scene compiled by MuJoCo.
#include "actors/env/hands.h"

#include <array>
#include <cmath>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "actors/env/mjcf.h"
#include "actors/env/task.h"

namespace pianola::env {
namespace {

constexpr const char* kHeader = "<option timestep=\"0.005\" impratio=\"10\"/>\n";

HandPlacement placement(Side side) {
  HandPlacement p;  // defaults: the right hand of §2.5
  if (side == Side::kLeft) {
    p.pos[1] = -0.15;
    p.tx_range[0] = -0.4605;
    p.tx_range[1] = 0.7605;
  }
  return p;
}

struct TwoHands {
  HandModel right, left;
  std::string xml;
  ModelPtr model;
  DataPtr data;
};

TwoHands build_two(const HandSpec& spec) {
  TwoHands t;
  t.right = spec.build(Side::kRight, placement(Side::kRight));
  t.left = spec.build(Side::kLeft, placement(Side::kLeft));
  MjcfParts parts = t.right.parts;
  parts += t.left.parts;
  t.xml = assemble_mjcf("hands_test", kHeader, parts);
  auto m = compile_mjcf(t.xml, "the two-hand test scene");
  EXPECT_TRUE(m.ok()) << m.status().message();
  if (!m.ok()) return t;
  t.model = std::move(m).value();
  t.data = DataPtr(mj_makeData(t.model.get()));
  mj_forward(t.model.get(), t.data.get());
  return t;
}

int id_of(const mjModel* m, mjtObj type, const std::string& name) { return mj_name2id(m, type, name.c_str()); }

std::array<double, 3> at(const mjtNum* v, int i) { return {v[3 * i], v[3 * i + 1], v[3 * i + 2]}; }

void expect_near3(const std::array<double, 3>& got, const std::array<double, 3>& want, double tol,
                  const std::string& what) {
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], tol) << what << " coordinate " << k;
}

class ShadowHandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto spec = find_hand("shadow_e3m5");
    ASSERT_TRUE(spec.has_value());
    hands_ = build_two(*spec);
    ASSERT_NE(hands_.model, nullptr);
    m_ = hands_.model.get();
    d_ = hands_.data.get();
  }
  const HandModel& hand(Side s) const { return s == Side::kRight ? hands_.right : hands_.left; }

  TwoHands hands_;
  const mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
};

int count_prefixed(const mjModel* m, mjtObj type, int n, const std::string& prefix) {
  int c = 0;
  for (int i = 0; i < n; ++i) {
    const char* name = mj_id2name(m, type, i);
    if (name != nullptr && std::string(name).rfind(prefix, 0) == 0) ++c;
  }
  return c;
}

TEST_F(ShadowHandTest, SizesMatchTheReducedActionSpace) {
  EXPECT_EQ(m_->nq, 46);
  EXPECT_EQ(m_->nv, 46);
  EXPECT_EQ(m_->nu, 38);
  EXPECT_EQ(m_->nbody, 1 + 50);
  EXPECT_EQ(m_->ntendon, 8);
  EXPECT_EQ(m_->nsensor, 76);
  EXPECT_EQ(m_->nsite, 10);
  for (Side s : {Side::kRight, Side::kLeft}) {
    const std::string pre = side_prefix(s);
    EXPECT_EQ(count_prefixed(m_, mjOBJ_JOINT, m_->njnt, pre), 23) << pre;
    EXPECT_EQ(count_prefixed(m_, mjOBJ_ACTUATOR, m_->nu, pre), 19) << pre;
    EXPECT_EQ(count_prefixed(m_, mjOBJ_BODY, m_->nbody, pre), 25) << pre;
    EXPECT_EQ(hand(s).layout.bodies.size(), 25u);
    // The removed joints are gone, their bodies stay.
    for (const char* j : {"THJ5", "THJ1", "LFJ5"}) EXPECT_LT(id_of(m_, mjOBJ_JOINT, pre + j), 0) << j;
    for (const char* b : {"thbase", "thdistal", "lfmetacarpal"}) EXPECT_GE(id_of(m_, mjOBJ_BODY, pre + b), 0) << b;
  }
}

TEST_F(ShadowHandTest, MassIs3794GramsPerHand) {
  for (Side s : {Side::kRight, Side::kLeft}) {
    double mass = 0;
    for (const auto& b : hand(s).layout.bodies) mass += m_->body_mass[id_of(m_, mjOBJ_BODY, b)];
    EXPECT_NEAR(mass, 3.794, 1e-9) << side_prefix(s);
    const int forearm = id_of(m_, mjOBJ_BODY, hand(s).layout.forearm_body);
    EXPECT_NEAR(m_->body_subtreemass[forearm], 3.794, 1e-9);
    // The forearm's inertial has no quat: principal axes = body axes.
    EXPECT_NEAR(m_->body_iquat[4 * forearm], 1.0, 1e-12);
    EXPECT_NEAR(m_->body_ipos[3 * forearm + 2], 0.09, 1e-12);
  }
}

struct TableRow {
  const char* actuator;             // without prefix
  std::vector<const char*> joints;  // the joint, or the tendon's two joints
  bool tendon;
  double kp;
  double ctrl_lo, ctrl_hi;
  std::optional<double> force;  // symmetric limit; none = unlimited
  double range_lo, range_hi;    // of each joint
};

// §2.1 table (reduced set), rows in action order; forearm_tx's ranges depend on the side.
std::vector<TableRow> table_2_1() {
  return {
      {"A_WRJ2", {"WRJ2"}, false, 10, -0.523599, 0.174533, 10, -0.523599, 0.174533},
      {"A_WRJ1", {"WRJ1"}, false, 8, -0.698132, 0.488692, 5, -0.698132, 0.488692},
      {"A_THJ4", {"THJ4"}, false, 1, 0, 1.22173, 2, 0, 1.22173},
      {"A_THJ3", {"THJ3"}, false, 0.5, -0.20944, 0.20944, 1, -0.20944, 0.20944},
      {"A_THJ2", {"THJ2"}, false, 1.5, 0, 0.698132, 1, 0, 0.698132},
      {"A_FFJ4", {"FFJ4"}, false, 1, -0.349066, 0.349066, 1, -0.349066, 0.349066},
      {"A_FFJ3", {"FFJ3"}, false, 1, -0.261799, 1.5708, 1, -0.261799, 1.5708},
      {"A_FFJ0", {"FFJ1", "FFJ2"}, true, 0.5, 0, 3.1415, 1, 0, 1.5708},
      {"A_MFJ4", {"MFJ4"}, false, 1, -0.349066, 0.349066, 1, -0.349066, 0.349066},
      {"A_MFJ3", {"MFJ3"}, false, 1, -0.261799, 1.5708, 1, -0.261799, 1.5708},
      {"A_MFJ0", {"MFJ1", "MFJ2"}, true, 0.5, 0, 3.1415, 1, 0, 1.5708},
      {"A_RFJ4", {"RFJ4"}, false, 1, -0.349066, 0.349066, 1, -0.349066, 0.349066},
      {"A_RFJ3", {"RFJ3"}, false, 1, -0.261799, 1.5708, 1, -0.261799, 1.5708},
      {"A_RFJ0", {"RFJ1", "RFJ2"}, true, 0.5, 0, 3.1415, 1, 0, 1.5708},
      {"A_LFJ4", {"LFJ4"}, false, 1, -0.349066, 0.349066, 1, -0.349066, 0.349066},
      {"A_LFJ3", {"LFJ3"}, false, 1, -0.261799, 1.5708, 1, -0.261799, 1.5708},
      {"A_LFJ0", {"LFJ1", "LFJ2"}, true, 0.5, 0, 3.1415, 1, 0, 1.5708},
      {"forearm_tx", {"forearm_tx"}, false, 300, 0, 0, std::nullopt, 0, 0},  // ranges per side below
      {"forearm_ty", {"forearm_ty"}, false, 300, 0, 0.06, std::nullopt, 0, 0.06},
  };
}

TEST_F(ShadowHandTest, JointsAndActuatorsMatchTable2_1) {
  for (Side s : {Side::kRight, Side::kLeft}) {
    const std::string pre = side_prefix(s);
    const auto& layout = hand(s).layout;
    auto rows = table_2_1();
    ASSERT_EQ(layout.actuators.size(), rows.size());
    const double tx_lo = s == Side::kRight ? -0.7605 : -0.4605;
    const double tx_hi = s == Side::kRight ? 0.4605 : 0.7605;
    rows[17].ctrl_lo = rows[17].range_lo = tx_lo;
    rows[17].ctrl_hi = rows[17].range_hi = tx_hi;
    for (size_t i = 0; i < rows.size(); ++i) {
      const TableRow& r = rows[i];
      const std::string what = pre + r.actuator;
      EXPECT_EQ(layout.actuators[i], what) << "action order, index " << i;
      const int a = id_of(m_, mjOBJ_ACTUATOR, what);
      ASSERT_GE(a, 0) << what;
      EXPECT_EQ(a, static_cast<int>(i) + (s == Side::kRight ? 0 : 19)) << what << " compiled order";
      EXPECT_DOUBLE_EQ(m_->actuator_gainprm[a * mjNGAIN], r.kp) << what;
      EXPECT_DOUBLE_EQ(m_->actuator_biasprm[a * mjNBIAS + 1], -r.kp) << what;
      EXPECT_EQ(m_->actuator_gaintype[a], mjGAIN_FIXED);
      EXPECT_EQ(m_->actuator_biastype[a], mjBIAS_AFFINE);
      EXPECT_EQ(m_->actuator_ctrllimited[a], 1) << what;
      EXPECT_DOUBLE_EQ(m_->actuator_ctrlrange[2 * a], r.ctrl_lo) << what;
      EXPECT_DOUBLE_EQ(m_->actuator_ctrlrange[2 * a + 1], r.ctrl_hi) << what;
      EXPECT_EQ(m_->actuator_forcelimited[a], r.force ? 1 : 0) << what;
      if (r.force) {
        EXPECT_DOUBLE_EQ(m_->actuator_forcerange[2 * a], -*r.force) << what;
        EXPECT_DOUBLE_EQ(m_->actuator_forcerange[2 * a + 1], *r.force) << what;
      }
      if (r.tendon) {
        EXPECT_EQ(m_->actuator_trntype[a], mjTRN_TENDON) << what;
        const int t = m_->actuator_trnid[2 * a];
        ASSERT_EQ(m_->tendon_num[t], 2);
        for (int k = 0; k < 2; ++k) {
          const int w = m_->tendon_adr[t] + k;
          EXPECT_EQ(m_->wrap_type[w], mjWRAP_JOINT);
          EXPECT_DOUBLE_EQ(m_->wrap_prm[w], 1.0) << "J0 = J1 + J2, coef 1";
        }
      } else {
        EXPECT_EQ(m_->actuator_trntype[a], mjTRN_JOINT) << what;
        EXPECT_EQ(m_->actuator_trnid[2 * a], id_of(m_, mjOBJ_JOINT, pre + r.joints[0])) << what;
      }
      for (const char* jn : r.joints) {
        const int j = id_of(m_, mjOBJ_JOINT, pre + jn);
        ASSERT_GE(j, 0) << pre + jn;
        EXPECT_EQ(m_->jnt_limited[j], 1) << jn;
        EXPECT_DOUBLE_EQ(m_->jnt_range[2 * j], r.range_lo) << jn;
        EXPECT_DOUBLE_EQ(m_->jnt_range[2 * j + 1], r.range_hi) << jn;
      }
    }
  }
}

TEST_F(ShadowHandTest, JointDynamicsMatch2_1And2_2) {
  for (Side s : {Side::kRight, Side::kLeft}) {
    for (const auto& jn : hand(s).layout.observed_joints) {
      const int j = id_of(m_, mjOBJ_JOINT, jn);
      ASSERT_GE(j, 0) << jn;
      const int dof = m_->jnt_dofadr[j];
      const bool forearm = jn.find("forearm_") != std::string::npos;
      const bool wrist = jn.find("WRJ") != std::string::npos;
      EXPECT_EQ(m_->jnt_type[j], forearm ? mjJNT_SLIDE : mjJNT_HINGE) << jn;
      EXPECT_NEAR(m_->dof_damping[dof], forearm ? 67.4762 : wrist ? 0.5 : 0.05, forearm ? 1e-3 : 1e-15) << jn;
      EXPECT_DOUBLE_EQ(m_->dof_armature[dof], 0.0002) << jn;
      EXPECT_DOUBLE_EQ(m_->dof_frictionloss[dof], 0.01) << jn;
      EXPECT_DOUBLE_EQ(m_->jnt_stiffness[j], 0.0) << jn;
    }
    // Critical damping for kp 300 at the forearm dof's inertia (3.794 kg + armature).
    const int tx = id_of(m_, mjOBJ_JOINT, std::string(side_prefix(s)) + "forearm_tx");
    EXPECT_NEAR(m_->dof_damping[m_->jnt_dofadr[tx]], 67.47621803, 1e-6);
  }
}

TEST_F(ShadowHandTest, CollisionGeomsUsePlasticParameters) {
  int geoms = 0;
  for (int g = 0; g < m_->ngeom; ++g) {
    ++geoms;
    EXPECT_EQ(m_->geom_contype[g], 1);
    EXPECT_EQ(m_->geom_conaffinity[g], 1);
    EXPECT_EQ(m_->geom_condim[g], 3);
    EXPECT_EQ(m_->geom_group[g], 3);
    EXPECT_DOUBLE_EQ(m_->geom_solref[g * mjNREF], 0.005);
    EXPECT_DOUBLE_EQ(m_->geom_solref[g * mjNREF + 1], 1);
    EXPECT_DOUBLE_EQ(m_->geom_solimp[g * mjNIMP], 0.5);
    EXPECT_DOUBLE_EQ(m_->geom_solimp[g * mjNIMP + 1], 0.99);
    EXPECT_DOUBLE_EQ(m_->geom_solimp[g * mjNIMP + 2], 0.0001);
    EXPECT_DOUBLE_EQ(m_->geom_friction[g * 3], 1);
  }
  // Per hand: forearm 2, wrist 5, palm 8, 4 fingers x 4, metacarpal 1, thumb 6.
  EXPECT_EQ(geoms, 2 * 38);
  for (Side s : {Side::kRight, Side::kLeft}) {
    const std::string pre = side_prefix(s);
    const int forearm = id_of(m_, mjOBJ_BODY, hand(s).layout.forearm_body);
    EXPECT_EQ(m_->body_geomnum[forearm], 2);
    const int box = id_of(m_, mjOBJ_GEOM, pre + "forearm_box");
    ASSERT_GE(box, 0);
    EXPECT_EQ(m_->geom_type[box], mjGEOM_BOX);
    EXPECT_DOUBLE_EQ(m_->geom_size[3 * box], 0.035);
    const int ff = id_of(m_, mjOBJ_GEOM, pre + "ffdistal_collision");
    ASSERT_GE(ff, 0);
    EXPECT_EQ(m_->geom_type[ff], mjGEOM_CAPSULE);
    EXPECT_DOUBLE_EQ(m_->geom_size[3 * ff], 0.00665);
    EXPECT_DOUBLE_EQ(m_->geom_size[3 * ff + 1], 0.00867);
    const int th = id_of(m_, mjOBJ_GEOM, pre + "thdistal_collision");
    ASSERT_GE(th, 0);
    EXPECT_DOUBLE_EQ(m_->geom_size[3 * th], 0.00814);
    EXPECT_DOUBLE_EQ(m_->geom_size[3 * th + 1], 0.00885);
  }
  // Excludes: (wrist, forearm), (thproximal, thmiddle) per hand.
  EXPECT_EQ(m_->nexclude, 4);
}

// §2.5 fingertip site world positions at reset (right hand; the left mirrors y).
struct Tip {
  const char* site;
  std::array<double, 3> right;
};
constexpr Tip kTips[] = {
    {"thdistal_site", {0.0550, 0.0471, 0.1114}},  {"ffdistal_site", {-0.0380, 0.1170, 0.1200}},
    {"mfdistal_site", {-0.0420, 0.1390, 0.1200}}, {"rfdistal_site", {-0.0380, 0.1610, 0.1200}},
    {"lfdistal_site", {-0.0295, 0.1830, 0.1200}},
};

TEST_F(ShadowHandTest, RestPoseMatches2_5) {
  for (Side s : {Side::kRight, Side::kLeft}) {
    const std::string pre = side_prefix(s);
    const double ys = s == Side::kRight ? 1 : -1;
    ASSERT_EQ(hand(s).layout.fingertip_sites.size(), 5u);
    for (size_t i = 0; i < 5; ++i) {
      EXPECT_EQ(hand(s).layout.fingertip_sites[i], pre + kTips[i].site) << "th, ff, mf, rf, lf order";
      const int site = id_of(m_, mjOBJ_SITE, pre + kTips[i].site);
      ASSERT_GE(site, 0);
      const auto& w = kTips[i].right;
      expect_near3(at(d_->site_xpos, site), {w[0], ys * w[1], w[2]}, 1e-3, pre + kTips[i].site);
      EXPECT_EQ(m_->site_type[site], mjGEOM_SPHERE);
      EXPECT_DOUBLE_EQ(m_->site_size[3 * site], 0.004);
      EXPECT_EQ(m_->site_group[site], 4);
    }
    expect_near3(at(d_->xpos, id_of(m_, mjOBJ_BODY, pre + "forearm")), {0.4, ys * 0.15, 0.13}, 1e-12, "forearm");
    expect_near3(at(d_->xpos, id_of(m_, mjOBJ_BODY, pre + "wrist")), {0.187, ys * 0.15, 0.12}, 1e-3, "wrist");
    expect_near3(at(d_->xpos, id_of(m_, mjOBJ_BODY, pre + "palm")), {0.153, ys * 0.15, 0.12}, 1e-3, "palm");
    expect_near3(at(d_->xpos, id_of(m_, mjOBJ_BODY, pre + "ffknuckle")), {0.058, ys * 0.117, 0.12}, 1e-3, "ffknuckle");
  }
}

TEST_F(ShadowHandTest, RightJointWorldAxesMatch2_5) {
  const double r = std::sqrt(0.5);
  const std::vector<std::pair<const char*, std::array<double, 3>>> want = {
      {"forearm_tx", {0, 1, 0}}, {"forearm_ty", {-1, 0, 0}}, {"WRJ2", {0, 0, 1}},  {"WRJ1", {0, -1, 0}},
      {"FFJ3", {0, -1, 0}},      {"MFJ3", {0, -1, 0}},       {"RFJ3", {0, -1, 0}}, {"LFJ3", {0, -1, 0}},
      {"FFJ2", {0, -1, 0}},      {"FFJ1", {0, -1, 0}},       {"LFJ1", {0, -1, 0}}, {"FFJ4", {0, 0, -1}},
      {"MFJ4", {0, 0, -1}},      {"RFJ4", {0, 0, 1}},        {"LFJ4", {0, 0, 1}},  {"THJ4", {r, -r, 0}},
      {"THJ3", {r, -r, 0}},      {"THJ2", {0, 0, -1}},
  };
  for (const auto& [name, axis] : want) {
    const int j = id_of(m_, mjOBJ_JOINT, std::string("rh_") + name);
    ASSERT_GE(j, 0) << name;
    expect_near3(at(d_->xaxis, j), axis, 1e-5, std::string("rh_") + name);
  }
}

// The left hand is the right one mirrored in the world xz-plane: positions (x, -y, z); hinge axes
// are axial vectors, so they mirror to -(x, -y, z); the slides keep their world direction (their
// ranges mirror instead).
TEST_F(ShadowHandTest, LeftHandMirrorsTheRight) {
  for (const auto& jn : hands_.right.layout.observed_joints) {
    const std::string base = jn.substr(3);
    const int jr = id_of(m_, mjOBJ_JOINT, jn), jl = id_of(m_, mjOBJ_JOINT, "lh_" + base);
    ASSERT_GE(jl, 0) << base;
    const auto ar = at(d_->xaxis, jr);
    const auto pr = at(d_->xanchor, jr);
    expect_near3(at(d_->xanchor, jl), {pr[0], -pr[1], pr[2]}, 1e-9, "anchor of " + base);
    if (m_->jnt_type[jr] == mjJNT_SLIDE) {
      expect_near3(at(d_->xaxis, jl), ar, 1e-9, "axis of " + base);
    } else {
      expect_near3(at(d_->xaxis, jl), {-ar[0], ar[1], -ar[2]}, 1e-9, "axis of " + base);
    }
  }
  for (const auto& bn : hands_.right.layout.bodies) {
    const auto pr = at(d_->xpos, id_of(m_, mjOBJ_BODY, bn));
    const auto pcom = at(d_->xipos, id_of(m_, mjOBJ_BODY, bn));
    const int bl = id_of(m_, mjOBJ_BODY, "lh_" + bn.substr(3));
    ASSERT_GE(bl, 0) << bn;
    expect_near3(at(d_->xpos, bl), {pr[0], -pr[1], pr[2]}, 1e-9, "body " + bn);
    // Every CoM lies on its body's z axis, which mirrors in every body (thdistal included).
    expect_near3(at(d_->xipos, bl), {pcom[0], -pcom[1], pcom[2]}, 1e-9, "com of " + bn);
  }
}

TEST_F(ShadowHandTest, SensorsFollowTheActuators) {
  for (Side s : {Side::kRight, Side::kLeft}) {
    const auto& layout = hand(s).layout;
    ASSERT_EQ(layout.actuator_force_sensors.size(), 19u);
    ASSERT_EQ(layout.actuator_velocity_sensors.size(), 19u);
    for (size_t i = 0; i < 19; ++i) {
      const int a = id_of(m_, mjOBJ_ACTUATOR, layout.actuators[i]);
      const int f = id_of(m_, mjOBJ_SENSOR, layout.actuator_force_sensors[i]);
      const int v = id_of(m_, mjOBJ_SENSOR, layout.actuator_velocity_sensors[i]);
      ASSERT_GE(f, 0);
      ASSERT_GE(v, 0);
      EXPECT_EQ(m_->sensor_type[f], mjSENS_ACTUATORFRC);
      EXPECT_EQ(m_->sensor_type[v], mjSENS_ACTUATORVEL);
      EXPECT_EQ(m_->sensor_objid[f], a);
      EXPECT_EQ(m_->sensor_objid[v], a);
    }
  }
  // After a step with nonzero controls the force sensor reads the actuator force.
  for (int a = 0; a < m_->nu; ++a)
    d_->ctrl[a] = 0.5 * (m_->actuator_ctrlrange[2 * a] + m_->actuator_ctrlrange[2 * a + 1]);
  mj_step(m_, d_);
  mj_forward(m_, d_);
  for (int a = 0; a < m_->nu; ++a) {
    const int f = id_of(m_, mjOBJ_SENSOR, std::string(mj_id2name(m_, mjOBJ_ACTUATOR, a)) + "_frc");
    EXPECT_DOUBLE_EQ(d_->sensordata[m_->sensor_adr[f]], d_->actuator_force[a]);
  }
}

TEST(HandRegistry, DefaultIsShadowAndLookupWorks) {
  const auto reg = hand_registry();
  ASSERT_FALSE(reg.empty());
  EXPECT_EQ(reg.front().name, "shadow_e3m5");
  EXPECT_TRUE(find_hand("shadow_e3m5").has_value());
  EXPECT_FALSE(find_hand("no_such_hand").has_value());
}

// Every registry entry: both sides build, compile together, the layout names exist with the spec's
// sizes, and 200 physics steps under random in-range controls stay finite without MuJoCo warnings.
TEST(HandRegistry, EveryEntryBuildsCompilesAndSteps) {
  for (const HandSpec& spec : hand_registry()) {
    SCOPED_TRACE(spec.name);
    EXPECT_FALSE(spec.summary.empty());
    TwoHands t = build_two(spec);
    ASSERT_NE(t.model, nullptr);
    const mjModel* m = t.model.get();
    mjData* d = t.data.get();
    for (const HandModel* h : {&t.right, &t.left}) {
      const HandLayout& l = h->layout;
      EXPECT_EQ(static_cast<int>(l.actuators.size()), spec.action_dim);
      EXPECT_EQ(static_cast<int>(l.observed_joints.size()), spec.observed_joints);
      EXPECT_EQ(l.actuator_force_sensors.size(), l.actuators.size());
      EXPECT_EQ(l.actuator_velocity_sensors.size(), l.actuators.size());
      EXPECT_EQ(l.fingertip_sites.size(), 5u);
      for (const auto& n : l.actuators) EXPECT_GE(id_of(m, mjOBJ_ACTUATOR, n), 0) << n;
      for (const auto& n : l.observed_joints) EXPECT_GE(id_of(m, mjOBJ_JOINT, n), 0) << n;
      for (const auto& n : l.fingertip_sites) EXPECT_GE(id_of(m, mjOBJ_SITE, n), 0) << n;
      for (const auto& n : l.bodies) EXPECT_GE(id_of(m, mjOBJ_BODY, n), 0) << n;
      for (const auto& n : l.actuator_force_sensors) EXPECT_GE(id_of(m, mjOBJ_SENSOR, n), 0) << n;
      for (const auto& n : l.actuator_velocity_sensors) EXPECT_GE(id_of(m, mjOBJ_SENSOR, n), 0) << n;
      EXPECT_GE(id_of(m, mjOBJ_BODY, l.forearm_body), 0);
    }
    EXPECT_EQ(m->nu, 2 * spec.action_dim);

    std::mt19937 rng(20240517);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int step = 0; step < 200; ++step) {
      if (step % 10 == 0) {  // a new target every control step (10 substeps)
        for (int a = 0; a < m->nu; ++a) {
          const double lo = m->actuator_ctrlrange[2 * a], hi = m->actuator_ctrlrange[2 * a + 1];
          d->ctrl[a] = lo + u(rng) * (hi - lo);
        }
      }
      mj_step(m, d);
    }
    for (int i = 0; i < m->nq; ++i) ASSERT_TRUE(std::isfinite(d->qpos[i])) << "qpos " << i;
    for (int i = 0; i < m->nv; ++i) ASSERT_TRUE(std::isfinite(d->qvel[i])) << "qvel " << i;
    for (int i = 0; i < m->nv; ++i) ASSERT_TRUE(std::isfinite(d->qacc[i])) << "qacc " << i;
    for (int w = 0; w < mjNWARNING; ++w) EXPECT_EQ(d->warning[w].number, 0) << "MuJoCo warning " << w;
    // The hands moved (the controls do something).
    double moved = 0;
    for (int i = 0; i < m->nq; ++i) moved += std::abs(d->qpos[i] - m->qpos0[i]);
    EXPECT_GT(moved, 0.1);
  }
}

// What a learner announces for a hand (transition_dims, no model compiled) is what that hand's env
// gives; the default hand gives the wire's Shadow sizes.
TEST(HandRegistry, EveryEntrysTransitionDimsMatchItsEnv) {
  for (const HandSpec& spec : hand_registry()) {
    SCOPED_TRACE(spec.name);
    SceneConfig config;
    config.hand = spec.name;
    auto dims = transition_dims(config);
    ASSERT_TRUE(dims.ok()) << dims.status().message();
    auto scene = build_scene(config);
    ASSERT_TRUE(scene.ok()) << scene.status().message();
    PianoEnv env(*scene, TaskConfig{});
    EXPECT_EQ(dims->state, env.dims().state);
    EXPECT_EQ(dims->action, env.dims().action);
    EXPECT_EQ(dims->state + kGoalDim, env.observation_dim());
  }
  auto shadow = transition_dims(SceneConfig{});
  ASSERT_TRUE(shadow.ok());
  EXPECT_EQ(shadow->state, kStateDim);
  EXPECT_EQ(shadow->action, kActionDim);
  SceneConfig unknown;
  unknown.hand = "allegro_v9";
  auto bad = transition_dims(unknown);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("scene.hand = 'allegro_v9'"), std::string::npos);
}

TEST(HandPlacementCheck, AcceptsTheReferencePlacementsAndNamesWhatIsWrong) {
  EXPECT_TRUE(check_placement(placement(Side::kRight)).ok());
  EXPECT_TRUE(check_placement(placement(Side::kLeft)).ok());

  HandPlacement reversed = placement(Side::kRight);
  std::swap(reversed.tx_range[0], reversed.tx_range[1]);
  Status st = check_placement(reversed);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("forearm_tx range"), std::string::npos) << st.message();

  HandPlacement outside = placement(Side::kRight);
  outside.tx_range[0] = 0.1;
  st = check_placement(outside);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("contain 0"), std::string::npos) << st.message();

  HandPlacement zero_quat;
  for (double& q : zero_quat.quat) q = 0;
  EXPECT_FALSE(check_placement(zero_quat).ok());

  HandPlacement nan_pos;
  nan_pos.pos[2] = std::nan("");
  EXPECT_FALSE(check_placement(nan_pos).ok());
}

// A placement that slipped past check_placement still cannot compile silently: MuJoCo's complaint
// comes back in the Status.
TEST(HandPlacementCheck, MuJoCoRejectsAReversedRange) {
  HandPlacement reversed = placement(Side::kRight);
  std::swap(reversed.tx_range[0], reversed.tx_range[1]);
  const HandModel h = build_shadow_e3m5(Side::kRight, reversed);
  auto m = compile_mjcf(assemble_mjcf("bad", kHeader, h.parts), "the reversed-range hand");
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(m.status().message().find("the reversed-range hand"), std::string::npos) << m.status().message();
  EXPECT_NE(m.status().message().find("rh_forearm_tx"), std::string::npos) << m.status().message();
}

}  // namespace
}  // namespace pianola::env
