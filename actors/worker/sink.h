// Where an actor's exploration steps go, and who acts before the learner has trained. The plain
// actor (actors/worker/actor.h) sends Transitions on pianola/transitions and explores uniformly
// during the warm-up; a DAgger collector (collector/) gives the actor an EpisodeSink instead: the
// expert acts during the warm-up, every step is relabelled with the expert's action, and
// LabelledSteps go out on pianola/dagger/steps. Everything else (joining the job, following the
// learner's weights and its insert credit, evaluation episodes, telemetry, leases) is the actor's.
//
// Called from the actor's stepping thread only, in this order: open() once; then per exploration
// episode begin_episode(), warmup_action() or not for each step, add() after each step, flush()
// whenever the actor sends (a full chunk, a credit hold, the episode's end), end_episode() after
// the last step; poll() between episodes and while the actor waits. Evaluation episodes (the
// student's mean action) are not seen by the sink.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <span>

#include "actors/env/task.h"
#include "actors/rollout/rollout.h"
#include "common/dds/bus.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola::actor {

// What the actor knows of the episode it starts.
struct EpisodeStart {
  uint64_t episode = 0;         // the actor's episode counter (0-based)
  uint64_t seed = 0;            // the episode's random stream (actor::episode_seed)
  uint64_t policy_version = 0;  // the learner's weights the episode starts with
  bool warmup = false;          // the sink's warm-up policy acts (warming_up() was true)
};

class EpisodeSink {
 public:
  virtual ~EpisodeSink() = default;

  // Once, after the job is joined and its env built, before the first episode: open publishers,
  // fetch what the sink needs (an expert). An error ends the actor's run with it (the job fails).
  // `env` is the actor's: the sink may play episodes on it here (e.g. to evaluate an expert).
  virtual Status open(Bus& bus, const JobSpec& spec, env::PianoEnv& env,
                      std::shared_ptr<const music::NoteTrajectory> clip) = 0;
  // Whether the warm-up policy acts, given the newest weights' update count (a plain actor uses
  // the learner's env steps against droq.warmup_steps; a collector: until the student trained).
  virtual bool warming_up(uint64_t learner_steps) const = 0;
  // The warm-up's action for `obs`, drawing any randomness from the episode's `rng`.
  virtual void warmup_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) = 0;
  virtual void begin_episode(const EpisodeStart& start) = 0;
  // One executed exploration step. The spans are valid only during the call.
  virtual void add(const rollout::StepView& step) = 0;
  // Sends what it holds; returns the steps sent to the learner (the insert credit counts them).
  virtual size_t flush() = 0;
  // Steps held and not yet sent (the credit counts them as spent).
  virtual size_t pending() const = 0;
  virtual void end_episode(const rollout::EpisodeResult& result) = 0;
  // Readers of what the sink sends: the actor waits while there are none (no learner yet).
  virtual int matched_readers() const = 0;
  // Periodic work off the step path (e.g. resending unacknowledged trajectories).
  virtual void poll() {}
};

}  // namespace pianola::actor
