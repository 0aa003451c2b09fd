// pianola's contact broadphase against MuJoCo 2.2.2's own collision pipeline, on the real scene.
#include "actors/env/broadphase.h"

#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "actors/env/physics.h"
#include "actors/env/scene.h"
#include "actors/env/task.h"
#include "common/music/builtin.h"

namespace pianola::env {
namespace {

std::shared_ptr<const Scene> make_scene(SceneConfig config) {
  auto scene = build_scene(config);
  EXPECT_TRUE(scene.ok()) << scene.status().message();
  return scene.ok() ? *scene : nullptr;
}

// Hands held up as the env does (otherwise they sag onto the keys and stay there).
void compensate_gravity(const Scene& scene, mjData* d) {
  for (const auto& hand : scene.hands)
    for (int b : hand.bodies) d->xfrc_applied[6 * b + 2] = scene.m()->body_mass[b] * 9.81;
}

bool same_bits(const double* a, const double* b, int n) {
  return std::memcmp(a, b, sizeof(double) * static_cast<size_t>(n)) == 0;
}

// Every field of every contact, in order.
::testing::AssertionResult same_contacts(const mjData* a, const mjData* b) {
  if (a->ncon != b->ncon) return ::testing::AssertionFailure() << "ncon " << a->ncon << " vs " << b->ncon;
  for (int i = 0; i < a->ncon; ++i) {
    const mjContact& x = a->contact[i];
    const mjContact& y = b->contact[i];
    if (x.geom1 != y.geom1 || x.geom2 != y.geom2)
      return ::testing::AssertionFailure()
             << "contact " << i << ": geoms " << x.geom1 << "," << x.geom2 << " vs " << y.geom1 << "," << y.geom2;
    if (x.dim != y.dim || !same_bits(&x.dist, &y.dist, 1) || !same_bits(x.pos, y.pos, 3) ||
        !same_bits(x.frame, y.frame, 9) || !same_bits(&x.includemargin, &y.includemargin, 1) ||
        !same_bits(x.friction, y.friction, 5) || !same_bits(x.solref, y.solref, mjNREF) ||
        !same_bits(x.solimp, y.solimp, mjNIMP))
      return ::testing::AssertionFailure() << "contact " << i << " (geoms " << x.geom1 << "," << x.geom2
                                           << ") differs in dim/dist/pos/frame/margin/friction/solref/solimp";
  }
  return ::testing::AssertionSuccess();
}

struct Tally {
  long contacts = 0, key_contacts = 0, hand_hand = 0;
};

// Steps `fast` with Physics (the broadphase, and sparse actuation unless turned off) and a twin
// with mj_step2/mj_step1 under the same seeded random controls; after every physics step, MuJoCo's
// own collision pass on a copy of the fast state must give the same contacts, and the twins must
// stay bit-identical.
Tally run_twins(const Scene& scene, Physics& physics, int physics_steps, uint64_t seed) {
  const mjModel* m = scene.m();
  DataPtr fast(mj_makeData(m)), twin(mj_makeData(m)), check(mj_makeData(m));
  compensate_gravity(scene, fast.get());
  compensate_gravity(scene, twin.get());
  physics.forward(fast.get());
  mj_forward(m, twin.get());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Tally tally;
  for (int step = 0; step < physics_steps; ++step) {
    if (step % 10 == 0) {
      for (int a = 0; a < m->nu; ++a) {
        const double lo = m->actuator_ctrlrange[2 * a], hi = m->actuator_ctrlrange[2 * a + 1];
        fast->ctrl[a] = twin->ctrl[a] = lo + (hi - lo) * u(rng);
      }
    }
    physics.step(fast.get());
    mj_step2(m, twin.get());
    mj_step1(m, twin.get());
    mj_copyData(check.get(), m, fast.get());
    mj_fwdPosition(m, check.get());
    EXPECT_TRUE(same_contacts(fast.get(), check.get())) << "physics step " << step;
    EXPECT_TRUE(same_contacts(fast.get(), twin.get())) << "physics step " << step;
    if (!same_bits(fast->qpos, twin->qpos, m->nq) || !same_bits(fast->qvel, twin->qvel, m->nv) ||
        !same_bits(fast->qacc, twin->qacc, m->nv) || !same_bits(fast->qfrc_actuator, twin->qfrc_actuator, m->nv)) {
      ADD_FAILURE() << "state differs from mj_step2/mj_step1 after physics step " << step;
      break;
    }
    if (::testing::Test::HasFailure()) break;
    for (int i = 0; i < fast->ncon; ++i) {
      const int c1 = m->geom_contype[fast->contact[i].geom1], c2 = m->geom_contype[fast->contact[i].geom2];
      ++tally.contacts;
      if (c1 == 0 || c2 == 0) ++tally.key_contacts;
      if (c1 != 0 && c2 != 0) ++tally.hand_hand;
    }
  }
  return tally;
}

TEST(Broadphase, SameContactsAndTrajectoryAsMujocoUnderRandomPlay) {
  auto scene = make_scene(SceneConfig{});
  ASSERT_TRUE(scene && scene->pair_pool);
  Physics physics(scene->m(), scene->pair_pool.get(), true);
  ASSERT_NE(physics.broadphase(), nullptr);
  const Tally t = run_twins(*scene, physics, 3000, 7);
  // The run must exercise what it checks: hands on keys and fingers against each other.
  EXPECT_GT(t.key_contacts, 300);
  EXPECT_GT(t.hand_hand, 1000);
  // And the culling must be doing its job: MuJoCo 2.2.2 sends ~1,000 pairs a step to its near phase.
  const auto& s = physics.broadphase()->stats();
  EXPECT_EQ(s.fallbacks, 0u);
  EXPECT_LT(static_cast<double>(s.candidates) / static_cast<double>(s.passes), 100.0);
  EXPECT_GE(static_cast<double>(s.candidates), static_cast<double>(t.contacts) / 8.0);  // box-box gives <= 8 per pair
}

TEST(Broadphase, SameAsMujocoWithoutHandCollisions) {
  SceneConfig config;
  config.hand_collisions = false;
  auto scene = make_scene(config);
  ASSERT_TRUE(scene && scene->pair_pool);
  Physics physics(scene->m(), scene->pair_pool.get(), true);
  const Tally t = run_twins(*scene, physics, 1500, 11);
  EXPECT_GT(t.key_contacts, 100);
  EXPECT_EQ(t.hand_hand, 0);
}

TEST(Broadphase, AFullPoolFallsBackToMujocoWithTheSameResult) {
  SceneConfig config;
  config.pair_pool = 3;
  auto scene = make_scene(config);
  ASSERT_TRUE(scene && scene->pair_pool);
  Physics physics(scene->m(), scene->pair_pool.get(), false);  // MuJoCo's own actuation, too
  ASSERT_FALSE(physics.actuation().has_value());
  const ContactBroadphase& bp = *physics.broadphase();
  EXPECT_EQ(bp.capacity(), 3);
  run_twins(*scene, physics, 1000, 3);
  EXPECT_GT(bp.stats().fallbacks, 0u);
  EXPECT_LT(bp.stats().fallbacks, bp.stats().passes);  // and some passes fit
}

TEST(Broadphase, EnvChoosesTheBroadphaseFromTheSceneConfig) {
  auto song = music::find_builtin_song("middle_c");
  ASSERT_TRUE(song);
  auto traj = music::make_trajectory(*song);
  ASSERT_TRUE(traj.ok());
  auto trajectory = std::make_shared<const music::NoteTrajectory>(std::move(traj).value());

  SceneConfig mujoco;
  mujoco.broadphase = Broadphase::kMujoco;
  auto plain_scene = make_scene(mujoco);
  auto fast_scene = make_scene(SceneConfig{});
  ASSERT_TRUE(plain_scene && fast_scene);
  EXPECT_EQ(plain_scene->pair_pool, nullptr);
  PianoEnv plain(plain_scene, TaskConfig{}), fast(fast_scene, TaskConfig{});
  EXPECT_EQ(plain.broadphase(), nullptr);
  ASSERT_NE(fast.broadphase(), nullptr);
  plain.reset(trajectory);
  fast.reset(trajectory);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> action(static_cast<size_t>(plain.action_dim()));
  while (!plain.done()) {
    for (auto& a : action) a = u(rng);
    const StepResult a = plain.step(action), b = fast.step(action);
    ASSERT_EQ(a.reward, b.reward) << "step " << plain.t();
    ASSERT_EQ(fast.done(), plain.done());
    ASSERT_EQ(0, std::memcmp(plain.observation().data(), fast.observation().data(), plain.observation().size_bytes()))
        << "step " << plain.t();
  }
  EXPECT_GT(fast.broadphase()->stats().passes, 10u * static_cast<uint64_t>(plain.t()));
}

TEST(Broadphase, NamesWhatAModelDoesThatItCannotReproduce) {
  auto scene = make_scene(SceneConfig{});
  ASSERT_TRUE(scene);
  ModelPtr m(mj_copyModel(nullptr, scene->m()));
  EXPECT_FALSE(broadphase_unsupported(m.get()).has_value());
  m->opt.collision = mjCOL_PAIR;  // explicit pairs only: the scene has none, so nothing collides
  const auto pairs_only = broadphase_unsupported(m.get());
  ASSERT_TRUE(pairs_only.has_value());
  EXPECT_NE(pairs_only->find("predefined"), std::string::npos) << *pairs_only;
  m->opt.collision = mjCOL_ALL;
  m->opt.enableflags |= mjENBL_OVERRIDE;
  const auto override_flag = broadphase_unsupported(m.get());
  ASSERT_TRUE(override_flag.has_value());
  EXPECT_NE(override_flag->find("overrides"), std::string::npos) << *override_flag;
}

TEST(Broadphase, ParsesItsNames) {
  EXPECT_EQ(*parse_broadphase("pianola"), Broadphase::kPianola);
  EXPECT_EQ(*parse_broadphase("mujoco"), Broadphase::kMujoco);
  auto bad = parse_broadphase("bullet");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("pianola, mujoco"), std::string::npos);
}

}  // namespace
}  // namespace pianola::env
