// SparseActuation against MuJoCo 2.2.2's own transmission and actuation stages, on the real scene.
#include "actors/env/actuation.h"

#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "actors/env/physics.h"
#include "actors/env/scene.h"

namespace pianola::env {
namespace {

std::shared_ptr<const Scene> make_scene() {
  SceneConfig config;
  config.broadphase = Broadphase::kMujoco;  // MuJoCo's own collision: this file tests actuation alone
  auto scene = build_scene(config);
  EXPECT_TRUE(scene.ok()) << scene.status().message();
  return scene.ok() ? *scene : nullptr;
}

// MuJoCo prints its warnings and appends them to MUJOCO_LOG.TXT in the working directory; the bad
// control test counts them instead.
int warnings_seen = 0;
struct CountWarnings {
  CountWarnings() : saved(mju_user_warning) {
    warnings_seen = 0;
    mju_user_warning = [](const char*) { ++warnings_seen; };
  }
  ~CountWarnings() { mju_user_warning = saved; }
  void (*saved)(const char*);
};

bool same_bits(const double* a, const double* b, size_t n) { return std::memcmp(a, b, sizeof(double) * n) == 0; }

// The first field where the two states differ, or "" if none does.
std::string first_difference(const mjModel* m, const mjData* a, const mjData* b) {
  const size_t nv = static_cast<size_t>(m->nv), nu = static_cast<size_t>(m->nu);
  const struct {
    const char* name;
    const double *x, *y;
    size_t n;
  } fields[] = {
      {"actuator_length", a->actuator_length, b->actuator_length, nu},
      {"actuator_moment", a->actuator_moment, b->actuator_moment, nu * nv},
      {"actuator_velocity", a->actuator_velocity, b->actuator_velocity, nu},
      {"actuator_force", a->actuator_force, b->actuator_force, nu},
      {"qfrc_actuator", a->qfrc_actuator, b->qfrc_actuator, nv},
      {"ten_velocity", a->ten_velocity, b->ten_velocity, static_cast<size_t>(m->ntendon)},
      {"qfrc_bias", a->qfrc_bias, b->qfrc_bias, nv},
      {"qfrc_passive", a->qfrc_passive, b->qfrc_passive, nv},
      {"qacc", a->qacc, b->qacc, nv},
      {"qpos", a->qpos, b->qpos, static_cast<size_t>(m->nq)},
      {"qvel", a->qvel, b->qvel, nv},
  };
  for (const auto& f : fields)
    if (!same_bits(f.x, f.y, f.n)) return f.name;
  if (a->warning[mjWARN_BADCTRL].number != b->warning[mjWARN_BADCTRL].number) return "bad-control warnings";
  return "";
}

struct Exercised {
  int clamped_controls = 0, limited_forces = 0, bad_controls = 0;
};

// Steps `physics` and a twin under mj_step2/mj_step1 with the same seeded controls: in range, far
// out of range (clamped), and now and then NaN (MuJoCo warns and zeroes all controls). Compares
// every actuation field and the state after every physics step.
Exercised run_twins(const mjModel* m, Physics& physics, int physics_steps, uint64_t seed) {
  DataPtr fast(mj_makeData(m)), twin(mj_makeData(m));
  for (int b = 1; b < m->nbody; ++b) {  // hands held up, so that they keep moving about the keys
    fast->xfrc_applied[6 * b + 2] = twin->xfrc_applied[6 * b + 2] = m->body_mass[b] * 9.81;
  }
  physics.forward(fast.get());
  mj_forward(m, twin.get());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 1.5);  // a quarter below and above each range
  Exercised seen;
  for (int step = 0; step < physics_steps; ++step) {
    if (step % 10 == 0) {
      for (int a = 0; a < m->nu; ++a) {
        const double lo = m->actuator_ctrlrange[2 * a], hi = m->actuator_ctrlrange[2 * a + 1];
        const double c = lo + (hi - lo) * u(rng);
        fast->ctrl[a] = twin->ctrl[a] = c;
        seen.clamped_controls += (m->actuator_ctrllimited[a] && (c < lo || c > hi)) ? 1 : 0;
      }
      if (step % 170 == 0) {
        fast->ctrl[step % m->nu] = twin->ctrl[step % m->nu] = std::nan("");
        ++seen.bad_controls;
      }
    }
    physics.step(fast.get());
    mj_step2(m, twin.get());
    mj_step1(m, twin.get());
    const std::string diff = first_difference(m, fast.get(), twin.get());
    if (!diff.empty()) {
      ADD_FAILURE() << diff << " differs from mj_step2/mj_step1 after physics step " << step;
      break;
    }
    for (int a = 0; a < m->nu; ++a)
      if (m->actuator_forcelimited[a] && std::abs(fast->actuator_force[a]) == m->actuator_forcerange[2 * a + 1])
        ++seen.limited_forces;
  }
  return seen;
}

TEST(SparseActuation, SameAsMujocoBitForBitUnderRandomOutOfRangeAndBadControls) {
  auto scene = make_scene();
  ASSERT_TRUE(scene);
  const mjModel* m = scene->m();
  ASSERT_FALSE(sparse_actuation_unsupported(m).has_value()) << *sparse_actuation_unsupported(m);
  Physics physics(m, nullptr, true);
  ASSERT_TRUE(physics.actuation().has_value());
  const CountWarnings count;
  // Per hand: 15 joint actuators and 4 tendon actuators over two joints each; of 38 x 134 entries.
  EXPECT_EQ(physics.actuation()->nonzeros(), 2 * (15 + 4 * 2));
  const Exercised seen = run_twins(m, physics, 2000, 17);
  // The run must reach what it checks: clamped controls, forces at their limits, bad controls.
  EXPECT_GT(seen.clamped_controls, 500);
  EXPECT_GT(seen.limited_forces, 1000);
  EXPECT_GE(seen.bad_controls, 10);
  EXPECT_EQ(warnings_seen, 2);  // mj_warning prints the first bad control of each twin
}

TEST(SparseActuation, SameAsMujocoWithActuationOrControlClampingDisabled) {
  auto scene = make_scene();
  ASSERT_TRUE(scene);
  const CountWarnings count;
  for (int flag : {mjDSBL_ACTUATION, mjDSBL_CLAMPCTRL}) {
    ModelPtr m(mj_copyModel(nullptr, scene->m()));
    m->opt.disableflags |= flag;
    Physics physics(m.get(), nullptr, true);
    ASSERT_TRUE(physics.actuation().has_value());
    run_twins(m.get(), physics, 300, 23);
    if (::testing::Test::HasFailure()) {
      ADD_FAILURE() << "with disable flag " << flag;
      return;
    }
  }
}

TEST(SparseActuation, TurnedOffRunsMujocosOwnStages) {
  auto scene = make_scene();
  ASSERT_TRUE(scene);
  const CountWarnings count;
  Physics physics(scene->m(), nullptr, false);
  EXPECT_FALSE(physics.actuation().has_value());
  EXPECT_TRUE(physics.actuation_note().empty());
  run_twins(scene->m(), physics, 200, 29);
}

// A model the fast path must refuse, and the words its reason must contain.
void expect_refused(const std::string& body, const std::string& words, const std::string& option = "") {
  const std::string xml = "<mujoco><option " + (option.empty() ? std::string("jacobian=\"sparse\"") : option) +
                          "/><worldbody><body name=\"a\"><joint name=\"h1\" type=\"hinge\"/>"
                          "<geom size=\"0.1\" mass=\"1\"/><site name=\"s\"/>"
                          "<body pos=\"0 0 0.3\"><joint name=\"h2\" type=\"hinge\"/><geom size=\"0.1\" mass=\"1\"/>"
                          "<body pos=\"0 0 0.3\"><joint name=\"h3\" type=\"hinge\"/><geom size=\"0.1\" mass=\"1\"/>"
                          "<body pos=\"0 0 0.3\"><joint name=\"b\" type=\"ball\"/><geom size=\"0.1\" mass=\"1\"/>"
                          "</body></body></body></body></worldbody>" +
                          body + "</mujoco>";
  auto model = compile_mjcf(xml, "the test model");
  ASSERT_TRUE(model.ok()) << model.status().message();
  Physics physics(model->get(), nullptr, true);
  EXPECT_FALSE(physics.actuation().has_value()) << body;
  EXPECT_NE(physics.actuation_note().find(words), std::string::npos)
      << body << ": '" << physics.actuation_note() << "' does not say '" << words << "'";
}

TEST(SparseActuation, NamesWhatAModelDoesThatItCannotReproduce) {
  const std::string fixed3 =
      "<tendon><fixed name=\"t\"><joint joint=\"h1\" coef=\"1\"/><joint joint=\"h2\" coef=\"1\"/>"
      "<joint joint=\"h3\" coef=\"1\"/></fixed></tendon>";
  expect_refused("<actuator><position joint=\"h1\"/></actuator>", "dense Jacobians", "jacobian=\"dense\"");
  expect_refused("<actuator><general joint=\"h1\" dyntype=\"filter\"/></actuator>", "activation dynamics");
  expect_refused("<actuator><position joint=\"h1\"/></actuator>", "implicit integrator",
                 "jacobian=\"sparse\" integrator=\"implicit\"");
  expect_refused("<actuator><motor joint=\"b\" gear=\"1 0 0 0 0 0\"/></actuator>", "ball or free joint");
  expect_refused("<actuator><general joint=\"h1\" gaintype=\"user\"/></actuator>", "muscle or user gain");
  expect_refused("<actuator><general joint=\"h1\" biastype=\"user\"/></actuator>", "muscle or user bias");
  expect_refused("<actuator><motor site=\"s\"/></actuator>", "site or slider-crank");
  expect_refused(fixed3 + "<actuator><motor tendon=\"t\"/></actuator>", "couples 3 joints");
  expect_refused("<actuator><motor joint=\"h1\"/><motor joint=\"h1\"/><motor joint=\"h1\"/></actuator>",
                 "moved by 3 actuators");
}

}  // namespace
}  // namespace pianola::env
