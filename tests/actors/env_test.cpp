// The piano task against the facts sheet (../shared/reference/robopianist-facts.md) and against
// independent recomputation: model numbers, observation layout, rewards, metrics, determinism, and
// a scripted hand that presses a key on time.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "actors/env/task.h"
#include "common/music/builtin.h"

namespace pianola::env {
namespace {

std::shared_ptr<const Scene> shadow_scene() {
  static std::shared_ptr<const Scene> scene = [] {
    auto s = build_scene(SceneConfig{});
    EXPECT_TRUE(s.ok()) << s.status().message();
    return s.ok() ? *s : nullptr;
  }();
  return scene;
}

std::shared_ptr<const music::NoteTrajectory> builtin_trajectory(const std::string& name) {
  auto song = music::find_builtin_song(name);
  EXPECT_TRUE(song.has_value()) << name;
  auto t = music::make_trajectory(*song);
  EXPECT_TRUE(t.ok()) << t.status().message();
  return std::make_shared<const music::NoteTrajectory>(std::move(t).value());
}

// A trajectory of `silence` empty steps, then `key` held for `hold` steps, then `tail` empty steps.
std::shared_ptr<const music::NoteTrajectory> one_note(int key, int silence, int hold, int tail) {
  std::vector<music::GoalStep> steps(static_cast<size_t>(silence + hold + tail));
  for (int t = silence; t < silence + hold; ++t) steps[static_cast<size_t>(t)].keys.set(static_cast<size_t>(key));
  return std::make_shared<const music::NoteTrajectory>(std::move(steps));
}

// The action that asks every actuator for `ctrl` (clipped into its range), sustain up.
std::vector<float> action_for_ctrl(const Scene& s, const std::vector<double>& ctrl_by_actuator) {
  const mjModel* m = s.m();
  std::vector<float> a;
  for (const auto& h : s.hands)
    for (int id : h.actuators) {
      const double lo = m->actuator_ctrlrange[2 * id], hi = m->actuator_ctrlrange[2 * id + 1];
      const double c = std::clamp(ctrl_by_actuator[static_cast<size_t>(id)], lo, hi);
      a.push_back(static_cast<float>(2 * (c - lo) / (hi - lo) - 1));
    }
  a.push_back(-1.0f);
  return a;
}

TEST(PianoModel, KeyPositionsAndColoursMatchTheFactsSheet) {
  // Appendix A, every 4th key and the ends, to 1e-4 m.
  const std::pair<int, double> table[] = {{0, -0.5992},  {1, -0.5875},  {4, -0.5400}, {9, -0.4695}, {13, -0.4225},
                                          {39, -0.0587}, {40, -0.0465}, {44, 0.0118}, {61, 0.2355}, {87, 0.5992}};
  for (auto [k, y] : table) EXPECT_NEAR(key_geometry(k).y, y, 6e-5) << "key " << k;
  int white = 0;
  for (int k = 0; k < kPianoKeys; ++k) white += key_geometry(k).black ? 0 : 1;
  EXPECT_EQ(white, 52);
  // Exact formulas: white key i at -0.59925 + 0.0235 i; twin and triplet black keys.
  EXPECT_DOUBLE_EQ(key_geometry(0).y, -0.59925);
  EXPECT_NEAR(key_geometry(87).y, 0.59925, 1e-12);
  EXPECT_NEAR(key_geometry(4).y, -1.221 / 2 + 3 * 0.0235, 1e-12);
  EXPECT_NEAR(key_geometry(85).y, -1.221 / 2 + (47 + 2 + 1) * 0.0235, 1e-12);
  EXPECT_NEAR(key_geometry(39).max_angle, 0.0665682, 1e-7);
  // The sheet prints atan(0.008 / 0.09) = 0.0886560 rad, 5.080 deg; the formula gives 0.08865588.
  EXPECT_DOUBLE_EQ(key_geometry(40).max_angle, std::atan(0.008 / 0.09));
  EXPECT_NEAR(key_geometry(40).max_angle * 180 / M_PI, 5.080, 5e-4);
  EXPECT_DOUBLE_EQ(key_geometry(40).body_x, -0.03);
  EXPECT_DOUBLE_EQ(key_geometry(40).body_z, 0.026);
}

TEST(PianoModel, SceneSizesMatchTheReferenceConfiguration) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  const mjModel* m = scene->m();
  EXPECT_EQ(m->nq, 134);
  EXPECT_EQ(m->nv, 134);
  EXPECT_EQ(m->nu, 38);
  EXPECT_DOUBLE_EQ(m->opt.timestep, 0.005);
  EXPECT_DOUBLE_EQ(m->opt.impratio, 10);
  PianoEnv env(scene, TaskConfig{});
  EXPECT_EQ(env.observation_dim(), kObservationDim);
  EXPECT_EQ(env.action_dim(), kActionDim);
  EXPECT_EQ(env.dims().state, kStateDim);
  // Keys are joints 0..87 in key order, with the spring of the facts sheet.
  for (int k = 0; k < kPianoKeys; ++k) {
    ASSERT_EQ(scene->key_qpos[k], k);
    const int j = mj_name2id(m, mjOBJ_JOINT, ("piano_key_joint_" + std::to_string(k)).c_str());
    EXPECT_DOUBLE_EQ(m->jnt_stiffness[j], 2.0);
    EXPECT_DOUBLE_EQ(m->qpos_spring[m->jnt_qposadr[j]], -0.0174533);
    EXPECT_DOUBLE_EQ(m->dof_damping[m->jnt_dofadr[j]], 0.05);
  }
  // Compiled inertia of a white key about its hinge, armature included (facts sheet §1.1, LOCAL).
  auto d = DataPtr(mj_makeData(m));
  mj_forward(m, d.get());
  std::vector<mjtNum> dense(static_cast<size_t>(m->nv) * static_cast<size_t>(m->nv));
  mj_fullM(m, dense.data(), d->qM);
  EXPECT_NEAR(dense[39 * static_cast<size_t>(m->nv) + 39], 0.00130169, 1e-7);
  EXPECT_NEAR(dense[40 * static_cast<size_t>(m->nv) + 40], 0.00105454, 1e-7);
}

TEST(PianoModel, KeysRestUnpressedAndAFullyPressedKeyReleasesQuickly) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  const mjModel* m = scene->m();
  auto d = DataPtr(mj_makeData(m));
  mj_forward(m, d.get());
  for (int i = 0; i < 200; ++i) mj_step(m, d.get());
  for (int k = 0; k < kPianoKeys; ++k) {
    EXPECT_LT(d->qpos[k], 0.001) << "key " << k << " should rest on its upper limit";
    EXPECT_GT(d->qpos[k], -0.002) << "key " << k;
  }
  // Facts sheet §1.3: a fully pressed white key drops below the press threshold within 3 substeps.
  d->qpos[39] = key_geometry(39).max_angle;
  d->qvel[39] = 0;
  mj_forward(m, d.get());
  int substeps = 0;
  while (key_geometry(39).max_angle - d->qpos[39] <= kKeyActivationTolerance && substeps < 100) {
    mj_step(m, d.get());
    ++substeps;
  }
  EXPECT_LE(substeps, 4);
  EXPECT_GE(substeps, 2);
}

TEST(PianoEnv, ObservationLayoutAtReset) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  PianoEnv env(scene, TaskConfig{});
  auto traj = builtin_trajectory("twinkle");
  env.reset(traj);
  auto obs = env.observation();
  ASSERT_EQ(obs.size(), static_cast<size_t>(kObservationDim));
  std::vector<float> goal(kGoalDim);
  music::goal_window(*traj, 0, goal);
  EXPECT_TRUE(std::equal(goal.begin(), goal.end(), obs.begin()));
  for (int k = 0; k < kPianoKeys; ++k) EXPECT_EQ(obs[static_cast<size_t>(kGoalDim + k)], 0.0f);
  EXPECT_EQ(obs[kGoalDim + 88], 0.0f);  // sustain
  // Fingertips at reset, right hand then left, th ff mf rf lf (facts sheet §2.5, to 1 mm).
  const double right[5][3] = {{0.0550, 0.0471, 0.1114},
                              {-0.0380, 0.1170, 0.1200},
                              {-0.0420, 0.1390, 0.1200},
                              {-0.0380, 0.1610, 0.1200},
                              {-0.0295, 0.1830, 0.1200}};
  for (int h = 0; h < 2; ++h)
    for (int f = 0; f < 5; ++f)
      for (int i = 0; i < 3; ++i) {
        const double want = right[f][i] * (i == 1 && h == 1 ? -1 : 1);
        EXPECT_NEAR(obs[static_cast<size_t>(kGoalDim + 89 + 15 * h + 3 * f + i)], want, 1e-3)
            << "hand " << h << " finger " << f << " axis " << i;
      }
  for (int j = 0; j < 46; ++j) EXPECT_EQ(obs[static_cast<size_t>(kGoalDim + 119 + j)], 0.0f);
}

TEST(PianoEnv, SameActionsGiveBitIdenticalObservationsAndRewards) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto traj = builtin_trajectory("c_major_scale_two_hands");
  PianoEnv a(scene, TaskConfig{}), b(scene, TaskConfig{});
  a.reset(traj);
  b.reset(traj);
  std::mt19937_64 ra(7), rb(7);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> act(kActionDim);
  int steps = 0;
  while (!a.done()) {
    for (auto& x : act) x = u(ra);
    const StepResult sa = a.step(act);
    for (auto& x : act) x = u(rb);
    const StepResult sb = b.step(act);
    ASSERT_EQ(std::memcmp(&sa.reward, &sb.reward, sizeof(float)), 0) << "step " << steps;
    ASSERT_EQ(std::memcmp(a.observation().data(), b.observation().data(), sizeof(float) * kObservationDim), 0)
        << "step " << steps;
    ASSERT_EQ(sa.done(), sb.done());
    ++steps;
  }
  EXPECT_EQ(steps, traj->num_steps());
  EXPECT_TRUE(b.done());
}

TEST(PianoEnv, EpisodeLengthAndTerminalGoal) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto traj = one_note(39, 3, 2, 1);  // 6 steps
  PianoEnv env(scene, TaskConfig{});
  env.reset(traj);
  std::vector<float> zero(kActionDim, 0.0f);
  StepResult r;
  int n = 0;
  while (!env.done()) {
    r = env.step(zero);
    ++n;
  }
  EXPECT_EQ(n, 6);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminal);
  // The terminal observation repeats the last step's goal rather than showing zeros.
  std::vector<float> goal(kGoalDim);
  music::goal_window(*traj, 5, goal);
  EXPECT_TRUE(std::equal(goal.begin(), goal.end(), env.observation().begin()));
  EXPECT_EQ(env.metrics().steps, 6);
}

// The OT term recomputed by brute force over all finger->key injections from the simulator state.
double brute_force_ot(const PianoEnv& env, const music::GoalStep& goal) {
  const Scene& s = env.scene();
  const mjModel* m = s.m();
  const mjData* d = env.data();
  std::vector<std::array<double, 3>> tips, keys;
  for (int h : {1, 0})
    for (int site : s.hands[static_cast<size_t>(h)].fingertip_sites)
      tips.push_back({d->site_xpos[3 * site], d->site_xpos[3 * site + 1], d->site_xpos[3 * site + 2]});
  for (int k = 0; k < kPianoKeys; ++k) {
    if (!goal.keys[static_cast<size_t>(k)]) continue;
    const int g = s.key_geoms[static_cast<size_t>(k)];
    keys.push_back({d->geom_xpos[3 * g] + 0.35 * m->geom_size[3 * g], d->geom_xpos[3 * g + 1],
                    d->geom_xpos[3 * g + 2] + 0.5 * m->geom_size[3 * g + 2]});
  }
  if (keys.empty()) return 1.0;
  EXPECT_LE(keys.size(), 4u);
  // Enumerate ordered choices of distinct fingers for the keys.
  double best = 1e300;
  std::vector<int> best_pick;
  std::vector<int> pick(keys.size());
  auto dist = [&](int f, size_t k) {
    double s2 = 0;
    for (int i = 0; i < 3; ++i)
      s2 += (tips[static_cast<size_t>(f)][i] - keys[k][i]) * (tips[static_cast<size_t>(f)][i] - keys[k][i]);
    return std::sqrt(s2);
  };
  std::function<void(size_t, int, double)> rec = [&](size_t k, int used, double cost) {
    if (k == keys.size()) {
      if (cost < best) best = cost, best_pick = pick;
      return;
    }
    for (int f = 0; f < 10; ++f) {
      if (used & (1 << f)) continue;
      pick[k] = f;
      rec(k + 1, used | (1 << f), cost + dist(f, k));
    }
  };
  rec(0, 0, 0);
  double sum = 0;
  for (size_t k = 0; k < keys.size(); ++k) {
    const double x = dist(best_pick[k], k);
    sum += x <= 0.01 ? 1.0 : std::exp(-0.5 * std::pow((x - 0.01) / 0.1 * 2.1459660262893472, 2));
  }
  return sum / static_cast<double>(keys.size());
}

TEST(PianoEnv, RewardTermsMatchAnIndependentRecomputation) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto traj = builtin_trajectory("chord_progression");
  PianoEnv env(scene, TaskConfig{});
  env.reset(traj);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> act(kActionDim);
  int checked = 0;
  while (!env.done()) {
    for (auto& x : act) x = u(rng);
    const int t = env.t();
    const music::GoalStep goal = traj->step(t);
    const StepResult r = env.step(act);
    EXPECT_NEAR(r.terms.fingering, brute_force_ot(env, goal), 1e-6) << "step " << t;
    EXPECT_NEAR(r.reward, r.terms.key_press + r.terms.sustain + r.terms.energy + r.terms.fingering + r.terms.collision,
                1e-5);
    EXPECT_LE(r.terms.energy, 0.0f);
    EXPECT_TRUE(r.terms.collision == 0.0f || r.terms.collision == 0.5f);
    // Sustain command: action in [-1, 1] -> [0, 1], pressed iff >= 0.5 (facts sheet §1.4, §6.2).
    const bool pedal = act[38] >= 0.0f;
    EXPECT_NEAR(r.terms.sustain, pedal == goal.sustain ? 1.0 : (goal.sustain ? 2.5e-4 : 1.0e-4), 2e-5);
    // Key press: 0.5 for no wrong key plus at most 0.5 for the goal keys.
    const bool wrong = (env.pressed() & ~goal.keys).any();
    if (goal.keys.none()) {
      EXPECT_FLOAT_EQ(r.terms.key_press, wrong ? 0.0f : 0.5f);
    }
    ++checked;
  }
  EXPECT_EQ(checked, traj->num_steps());
}

TEST(PianoEnv, NoFingeringVariantDropsOnlyTheFingeringTerm) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto traj = builtin_trajectory("twinkle");
  TaskConfig none;
  none.fingering = FingeringReward::kNone;
  PianoEnv a(scene, TaskConfig{}), b(scene, none);
  a.reset(traj);
  b.reset(traj);
  std::vector<float> act(kActionDim, 0.1f);
  for (int i = 0; i < 20; ++i) {
    const StepResult ra = a.step(act), rb = b.step(act);
    EXPECT_EQ(rb.terms.fingering, 0.0f);
    EXPECT_GT(ra.terms.fingering, 0.0f);
    EXPECT_EQ(ra.terms.key_press, rb.terms.key_press);
    EXPECT_EQ(ra.terms.energy, rb.terms.energy);
  }
  ASSERT_TRUE(parse_reward_variant("none").ok());
  auto bad = parse_reward_variant("human");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("known: ot, none"), std::string::npos);
}

TEST(PianoEnv, GravityCompensationHoldsTheHandsUp) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  const mjModel* m = scene->m();
  std::vector<double> rest(static_cast<size_t>(m->nu), 0.0);
  const auto act = action_for_ctrl(*scene, rest);
  auto sag = [&](bool compensate) {
    TaskConfig c;
    c.gravity_compensation = compensate;
    PianoEnv env(scene, c);
    env.reset(one_note(0, 40, 1, 1));
    const float z0 = env.observation()[kGoalDim + 89 + 5];  // right ff tip z
    for (int i = 0; i < 40; ++i) (void)env.step(act);
    return z0 - env.observation()[kGoalDim + 89 + 5];
  };
  const double with = sag(true), without = sag(false);
  EXPECT_LT(std::abs(with), 0.002) << "compensated hand moved " << with << " m";
  EXPECT_GT(without, 2 * std::abs(with) + 0.002) << "uncompensated hand should sag";
}

// The one-pass joint forces equal MuJoCo's own mj_applyFT of each body's weight at its centre of
// mass, in random poses of both hands (all hand bodies compensated, the piano not).
TEST(PianoEnv, GravityCompensationEqualsApplyingEachBodysWeight) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  const mjModel* m = scene->m();
  std::vector<int> bodies;
  for (const auto& hand : scene->hands) bodies.insert(bodies.end(), hand.bodies.begin(), hand.bodies.end());
  ASSERT_EQ(bodies.size(), 50u);
  GravityCompensation gc(m, bodies);
  DataPtr d(mj_makeData(m));
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> expected(static_cast<size_t>(m->nv));
  for (int trial = 0; trial < 20; ++trial) {
    for (int j = 0; j < m->njnt; ++j) {
      const double lo = m->jnt_range[2 * j], hi = m->jnt_range[2 * j + 1];
      d->qpos[m->jnt_qposadr[j]] = m->jnt_limited[j] ? lo + (hi - lo) * u(rng) : 0.0;
    }
    mj_forward(m, d.get());
    std::fill(expected.begin(), expected.end(), 0.0);
    for (int b : bodies) {
      double force[3] = {0, 0, -m->opt.gravity[2] * m->body_mass[b]}, torque[3] = {0, 0, 0};
      mj_applyFT(m, d.get(), force, torque, d->xipos + 3 * b, b, expected.data());
    }
    gc.apply(m, d.get());
    double scale = 0;
    for (double e : expected) scale = std::max(scale, std::abs(e));
    ASSERT_GT(scale, 0.1);  // the forearm slides alone carry a hand's weight
    for (int v = 0; v < m->nv; ++v)
      ASSERT_NEAR(d->qfrc_applied[v], expected[static_cast<size_t>(v)], 1e-12 * scale)
          << "dof " << v << " trial " << trial;
  }
}

// A scripted right hand: forearm_tx puts the index fingertip over C5 (key 51), the index finger
// hovers curled at 1.2 rad, and presses (index J3 to its 1.5708 limit, wrist flexed 0.15 rad) exactly
// on the steps the note is due. The key must register as pressed on those steps and no others.
class ScriptedPress : public ::testing::TestWithParam<bool> {};

TEST_P(ScriptedPress, FingerPressesAKeyOnTimeAndScoresF1One) {
  SceneConfig config;
  config.hand_collisions = GetParam();
  auto built = build_scene(config);
  ASSERT_TRUE(built.ok()) << built.status().message();
  auto scene = *built;
  if (!GetParam()) {
    // Hands keep contype 1 (they still press keys) but accept no contact from each other.
    const int tip = mj_name2id(scene->m(), mjOBJ_GEOM, "rh_ffdistal_collision");
    ASSERT_GE(tip, 0);
    EXPECT_EQ(scene->m()->geom_conaffinity[tip], 0);
    EXPECT_EQ(scene->m()->geom_contype[tip], 1);
  }
  const mjModel* m = scene->m();
  constexpr int kKey = 51, kSilence = 20, kHold = 20, kTail = 15;
  auto traj = one_note(kKey, kSilence, kHold, kTail);
  PianoEnv env(scene, TaskConfig{});
  env.reset(traj);
  auto id = [m](const char* n) {
    const int i = mj_name2id(m, mjOBJ_ACTUATOR, n);
    EXPECT_GE(i, 0) << n;
    return static_cast<size_t>(i);
  };
  std::vector<double> ctrl(static_cast<size_t>(m->nu), 0.0);
  ctrl[id("rh_forearm_tx")] = key_geometry(kKey).y - 0.117;                           // the ff tip starts at y = 0.117
  for (const char* f : {"rh_A_MFJ3", "rh_A_RFJ3", "rh_A_LFJ3"}) ctrl[id(f)] = -0.26;  // lift the others
  double hold_reward = 1e9;
  while (!env.done()) {
    const int t = env.t();
    const bool press = t >= kSilence && t < kSilence + kHold;
    ctrl[id("rh_A_FFJ3")] = press ? 1.5708 : 1.2;
    ctrl[id("rh_A_WRJ1")] = press ? 0.15 : 0.0;
    const StepResult r = env.step(action_for_ctrl(*scene, ctrl));
    EXPECT_EQ(env.pressed()[kKey], press) << "step " << t;
    EXPECT_EQ(env.pressed().count(), press ? 1u : 0u) << "step " << t;
    if (press) hold_reward = std::min(hold_reward, static_cast<double>(r.reward));
  }
  const EpisodeMetrics mt = env.metrics();
  EXPECT_DOUBLE_EQ(mt.f1, 1.0);
  EXPECT_DOUBLE_EQ(mt.precision, 1.0);
  EXPECT_DOUBLE_EQ(mt.recall, 1.0);
  EXPECT_DOUBLE_EQ(mt.sustain_f1, 1.0);
  // Key fully down, no wrong key, pedal right, no forearm contact: close to the ~3.5 maximum.
  EXPECT_GT(hold_reward, 3.3);
}

INSTANTIATE_TEST_SUITE_P(HandCollisions, ScriptedPress, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "On" : "Off"; });

TEST(PianoEnv, RandomPolicyScoresFarBelowPerfect) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto traj = builtin_trajectory("twinkle");
  PianoEnv env(scene, TaskConfig{});
  env.reset(traj);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> act(kActionDim);
  while (!env.done()) {
    for (auto& x : act) x = u(rng);
    (void)env.step(act);
  }
  const EpisodeMetrics mt = env.metrics();
  EXPECT_EQ(mt.steps, traj->num_steps());
  EXPECT_LT(mt.f1, 0.5);
  EXPECT_GE(mt.f1, 0.0);
}

TEST(PianoScene, UnknownHandAndBadConfigAreClearErrors) {
  SceneConfig c;
  c.hand = "tentacle";
  auto s = build_scene(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("unknown hand 'tentacle'"), std::string::npos) << s.status().message();
  EXPECT_NE(s.status().message().find("shadow_e3m5"), std::string::npos);
  SceneConfig dt;
  dt.physics_dt = 0;
  EXPECT_FALSE(build_scene(dt).ok());
  TaskConfig t;
  t.ot_margin = 0;
  const Status st = validate(t);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("ot_margin"), std::string::npos);
  // MuJoCo's own complaint reaches the caller.
  auto broken = compile_mjcf("<mujoco><worldbody><geom type=\"box\"/></worldbody></mujoco>", "a broken test model");
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find("a broken test model"), std::string::npos);
}

}  // namespace
}  // namespace pianola::env
