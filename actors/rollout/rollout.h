// One episode of the piano task: a PianoEnv (actors/env/task.h) played on one clip by a controller
// (usually a policy) with the episode's seeded random stream. The one episode loop of pianola: the
// actor (actors/worker) publishes transitions from the per-step hook, `pianola eval` scores
// checkpoints with it, and a collector relabels steps there with an expert's action.
//
// Deterministic: the env draws no random numbers, the controller draws only from the rng passed to
// it, which is std::mt19937_64 seeded with EpisodeOptions::seed at the start of the episode; so the
// same env settings, clip, controller (same weights) and seed give bit-identical actions, rewards
// and observations. Not thread-safe: one episode of one env at a time (the env has one mjData).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <span>

#include "actors/env/metrics.h"
#include "actors/env/task.h"
#include "common/messages.h"
#include "common/music/trajectory.h"
#include "common/policy/interface.h"

namespace pianola::rollout {

// Chooses one step's action: fills `action` (action_dim values in [-1, 1]) for `observation`,
// drawing any randomness from `rng` (the episode's stream) and nowhere else.
using Controller =
    std::function<void(std::span<const float> observation, std::mt19937_64& rng, std::span<float> action)>;

// The policy's deterministic action (evaluation); draws nothing from rng. `policy` is borrowed.
Controller mean_actions(policy::Policy& policy);
// A sample from the policy (exploration). `policy` is borrowed.
Controller sampled_actions(policy::Policy& policy);
// Every component uniform in [-1, 1] (warm-up exploration): uniform_action below.
Controller uniform_actions();
// Fills `action` with std::uniform_real_distribution<float>(-1, 1) draws from rng, in order.
void uniform_action(std::mt19937_64& rng, std::span<float> action);

// One executed step, as the hook sees it. The spans are valid only during the hook call.
struct StepView {
  int t = 0;                                // the step executed (env.t() before it), 0-based
  std::span<const float> observation;       // what the action was chosen from
  std::span<const float> action;            // what the env was given
  env::StepResult result;                   // reward, weighted terms, terminal / truncated
  std::span<const float> next_observation;  // the env's observation after the step
  bool done = false;                        // the episode ended with this step
};
using StepHook = std::function<void(const StepView& step)>;

struct EpisodeOptions {
  uint64_t seed = 0;           // seeds the rng the controller draws from
  StepHook on_step;            // optional: called after every step
  std::function<bool()> stop;  // optional: checked before every step; true ends the episode early
};

// What eval and EpisodeStats report of one episode.
struct EpisodeResult {
  bool complete = false;        // the env reached done(); false when stop() ended the episode first
  int steps = 0;                // steps executed
  double episode_return = 0;    // sum of the step rewards, in step order, in double
  env::EpisodeMetrics metrics;  // F1, precision, recall, sustain scores (means over the steps)
  RewardTerms terms;            // the episode's sum of each weighted reward term
};

// Resets `env` to `clip` and steps it with `controller` until done() or options.stop(). `env` and
// the controller are borrowed for the call; the env is left at the episode's last state.
EpisodeResult run_episode(env::PianoEnv& env, std::shared_ptr<const music::NoteTrajectory> clip,
                          const Controller& controller, const EpisodeOptions& options = {});

}  // namespace pianola::rollout
