// The episode loop (actors/rollout): every reward variant of the task played for an episode through
// it, the hook's view of each step, stopping early, and determinism (same seed, same rollout).
#include "actors/rollout/rollout.h"

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/music/builtin.h"
#include "common/policy/registry.h"

namespace pianola::rollout {
namespace {

std::shared_ptr<const env::Scene> shadow_scene() {
  static std::shared_ptr<const env::Scene> scene = [] {
    auto s = env::build_scene(env::SceneConfig{});
    EXPECT_TRUE(s.ok()) << s.status().message();
    return s.ok() ? *s : nullptr;
  }();
  return scene;
}

// The first `steps` steps of a built-in song (a short clip keeps the test quick).
std::shared_ptr<const music::NoteTrajectory> clip_of(const std::string& song, int steps) {
  auto s = music::find_builtin_song(song);
  EXPECT_TRUE(s.has_value()) << song;
  if (!s) return nullptr;
  auto t = music::make_trajectory(*s);
  EXPECT_TRUE(t.ok()) << t.status().message();
  if (!t.ok()) return nullptr;
  EXPECT_GE(t->num_steps(), steps) << song;
  return std::make_shared<const music::NoteTrajectory>(t->slice(0, std::min(steps, t->num_steps())));
}

bool finite(const RewardTerms& t) {
  return std::isfinite(t.key_press) && std::isfinite(t.sustain) && std::isfinite(t.energy) &&
         std::isfinite(t.fingering) && std::isfinite(t.collision);
}

void expect_unit(double v, const char* what) {
  EXPECT_TRUE(std::isfinite(v)) << what;
  EXPECT_GE(v, 0.0) << what;
  EXPECT_LE(v, 1.0) << what;
}

// STYLE.md point 3: every entry of the reward-variant list builds an env and plays an episode of
// uniform random actions through the rollout.
TEST(RewardVariants, EveryVariantPlaysAnEpisodeThroughTheRollout) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto clip = clip_of("twinkle", 120);
  ASSERT_NE(clip, nullptr);
  ASSERT_FALSE(env::reward_variants().empty());
  for (const env::RewardVariant& v : env::reward_variants()) {
    SCOPED_TRACE(v.name);
    auto parsed = env::parse_reward_variant(v.name);
    ASSERT_TRUE(parsed.ok()) << parsed.status().message();
    EXPECT_EQ(*parsed, v.fingering);
    env::TaskConfig config;
    config.fingering = v.fingering;
    env::PianoEnv penv(scene, config);
    EpisodeOptions options;
    options.seed = 11;
    double hook_return = 0;
    int hook_steps = 0;
    options.on_step = [&](const StepView& s) {
      EXPECT_TRUE(std::isfinite(s.result.reward)) << "step " << s.t;
      EXPECT_TRUE(finite(s.result.terms)) << "step " << s.t;
      EXPECT_NEAR(s.result.reward,
                  s.result.terms.key_press + s.result.terms.sustain + s.result.terms.energy + s.result.terms.fingering +
                      s.result.terms.collision,
                  1e-4)
          << "step " << s.t;
      hook_return += s.result.reward;
      ++hook_steps;
    };
    const EpisodeResult r = run_episode(penv, clip, uniform_actions(), options);
    EXPECT_TRUE(r.complete);
    EXPECT_EQ(r.steps, clip->num_steps());
    EXPECT_EQ(r.metrics.steps, r.steps);
    EXPECT_EQ(hook_steps, r.steps);
    EXPECT_TRUE(std::isfinite(r.episode_return));
    EXPECT_DOUBLE_EQ(r.episode_return, hook_return);
    EXPECT_TRUE(finite(r.terms));
    expect_unit(r.metrics.f1, "f1");
    expect_unit(r.metrics.precision, "precision");
    expect_unit(r.metrics.recall, "recall");
    expect_unit(r.metrics.sustain_f1, "sustain_f1");
    if (v.fingering == env::FingeringReward::kNone) {
      EXPECT_EQ(r.terms.fingering, 0.0f);
    }
  }
}

TEST(Rollout, TheHookSeesEveryStepInOrderWithItsObservationsAndAction) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto clip = clip_of("twinkle", 40);
  ASSERT_NE(clip, nullptr);
  env::PianoEnv penv(scene, env::TaskConfig{});
  std::vector<float> last_next;
  std::vector<float> chosen;
  int expect_t = 0;
  EpisodeOptions options;
  options.seed = 3;
  options.on_step = [&](const StepView& s) {
    EXPECT_EQ(s.t, expect_t++);
    ASSERT_EQ(s.observation.size(), static_cast<size_t>(penv.observation_dim()));
    ASSERT_EQ(s.next_observation.size(), s.observation.size());
    ASSERT_EQ(s.action.size(), static_cast<size_t>(penv.action_dim()));
    EXPECT_EQ(std::vector<float>(s.action.begin(), s.action.end()), chosen);
    if (!last_next.empty()) {
      EXPECT_EQ(std::vector<float>(s.observation.begin(), s.observation.end()), last_next);
    }
    last_next.assign(s.next_observation.begin(), s.next_observation.end());
    EXPECT_EQ(s.done, s.t + 1 == clip->num_steps());
    EXPECT_EQ(s.result.truncated, s.done);
  };
  const Controller uniform = uniform_actions();
  const EpisodeResult r = run_episode(
      penv, clip,
      [&](std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
        uniform(obs, rng, action);
        chosen.assign(action.begin(), action.end());
      },
      options);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(expect_t, clip->num_steps());
}

TEST(Rollout, StopEndsTheEpisodeEarlyAndSaysSo) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto clip = clip_of("twinkle", 40);
  ASSERT_NE(clip, nullptr);
  env::PianoEnv penv(scene, env::TaskConfig{});
  int steps = 0;
  EpisodeOptions options;
  options.on_step = [&](const StepView&) { ++steps; };
  options.stop = [&] { return steps == 7; };
  const EpisodeResult r = run_episode(penv, clip, uniform_actions(), options);
  EXPECT_FALSE(r.complete);
  EXPECT_EQ(r.steps, 7);
  EXPECT_EQ(penv.t(), 7);
  EXPECT_FALSE(penv.done());
}

// Everything one episode produced, step by step.
struct Trace {
  std::vector<std::vector<float>> observations, actions;
  std::vector<float> rewards;
  EpisodeResult result;
};

Trace trace(env::PianoEnv& penv, std::shared_ptr<const music::NoteTrajectory> clip, const Controller& c,
            uint64_t seed) {
  Trace t;
  EpisodeOptions options;
  options.seed = seed;
  options.on_step = [&](const StepView& s) {
    t.observations.emplace_back(s.observation.begin(), s.observation.end());
    t.actions.emplace_back(s.action.begin(), s.action.end());
    t.rewards.push_back(s.result.reward);
  };
  t.result = run_episode(penv, std::move(clip), c, options);
  return t;
}

void expect_identical(const Trace& a, const Trace& b) {
  ASSERT_EQ(a.actions.size(), b.actions.size());
  for (size_t i = 0; i < a.actions.size(); ++i) {
    ASSERT_EQ(a.actions[i], b.actions[i]) << "action of step " << i;
    ASSERT_EQ(a.observations[i], b.observations[i]) << "observation of step " << i;
    ASSERT_EQ(a.rewards[i], b.rewards[i]) << "reward of step " << i;
  }
  EXPECT_EQ(a.result.episode_return, b.result.episode_return);
  EXPECT_EQ(a.result.metrics.f1, b.result.metrics.f1);
  EXPECT_EQ(a.result.metrics.sustain_f1, b.result.metrics.sustain_f1);
}

// STYLE.md point 11: same seed, same rollout, for a sampling policy (from the registry, synthetic
// weights) and for uniform actions; in a fresh env and in one that already played an episode.
TEST(RolloutDeterminism, SameSeedSameRollout) {
  auto scene = shadow_scene();
  ASSERT_NE(scene, nullptr);
  auto clip = clip_of("c_major_scale_two_hands", 60);
  ASSERT_NE(clip, nullptr);
  env::PianoEnv a(scene, env::TaskConfig{}), b(scene, env::TaskConfig{});

  const policy::PolicyArchitecture arch = policy::policy_registry().front();
  std::mt19937_64 wrng(31);
  std::vector<Tensor> ts;
  for (const policy::TensorShape& s : arch.tensor_shapes(a.observation_dim(), a.action_dim())) {
    size_t n = 1;
    for (uint32_t d : s.shape) n *= d;
    std::uniform_real_distribution<float> u(-0.06f, 0.06f);
    Tensor t{s.name, s.shape, std::vector<float>(n)};
    for (float& x : t.values) x = u(wrng);
    ts.push_back(std::move(t));
  }
  auto pa = policy::load_policy(arch.name, ts), pb = policy::load_policy(arch.name, ts);
  ASSERT_TRUE(pa.ok()) << pa.status().message();
  ASSERT_TRUE(pb.ok()) << pb.status().message();

  const Trace first = trace(a, clip, sampled_actions(**pa), 77);
  const Trace second = trace(b, clip, sampled_actions(**pb), 77);
  expect_identical(first, second);
  expect_identical(first, trace(a, clip, sampled_actions(**pa), 77));  // the same env, again

  const Trace other = trace(b, clip, sampled_actions(**pb), 78);
  ASSERT_EQ(other.actions.size(), first.actions.size());
  EXPECT_NE(other.actions.front(), first.actions.front()) << "the seed must reach the policy's noise";

  expect_identical(trace(a, clip, uniform_actions(), 5), trace(b, clip, uniform_actions(), 5));
  // The mean action draws nothing: any seed gives the same episode.
  expect_identical(trace(a, clip, mean_actions(**pa), 1), trace(b, clip, mean_actions(**pb), 2));
}

}  // namespace
}  // namespace pianola::rollout
