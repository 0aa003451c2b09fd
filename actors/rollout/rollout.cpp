#include "actors/rollout/rollout.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace pianola::rollout {

Controller mean_actions(policy::Policy& policy) {
  return [&policy](std::span<const float> obs, std::mt19937_64&, std::span<float> action) {
    policy.mean_action(obs, action);
  };
}

Controller sampled_actions(policy::Policy& policy) {
  return [&policy](std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
    policy.sample_action(obs, rng, action);
  };
}

Controller uniform_actions() {
  return [](std::span<const float>, std::mt19937_64& rng, std::span<float> action) { uniform_action(rng, action); };
}

void uniform_action(std::mt19937_64& rng, std::span<float> action) {
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  for (float& a : action) a = uniform(rng);
}

EpisodeResult run_episode(env::PianoEnv& env, std::shared_ptr<const music::NoteTrajectory> clip,
                          const Controller& controller, const EpisodeOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::vector<float> obs(static_cast<size_t>(env.observation_dim()));
  std::vector<float> action(static_cast<size_t>(env.action_dim()));
  env.reset(std::move(clip));
  EpisodeResult r;
  while (!env.done() && !(options.stop && options.stop())) {
    // A copy: step() rewrites the env's observation, and the hook sees both.
    const std::span<const float> now = env.observation();
    std::copy(now.begin(), now.end(), obs.begin());
    controller(obs, rng, action);
    StepView v;
    v.t = env.t();
    v.result = env.step(action);
    r.episode_return += v.result.reward;
    ++r.steps;
    if (options.on_step) {
      v.observation = obs;
      v.action = action;
      v.next_observation = env.observation();
      v.done = env.done();
      options.on_step(v);
    }
  }
  r.complete = env.done();
  r.metrics = env.metrics();
  r.terms = env.episode_terms();
  return r;
}

}  // namespace pianola::rollout
