// The actor: a stateless worker that plays one job's clip with the job's latest policy and
// publishes what it sees. It holds no learning state: the job (song, clip, seed, config) comes from
// the job's JobSpec on pianola/jobs, the policy from PolicyWeights on pianola/weights, both
// transient-local, so an actor started (or restarted) at any time picks up where the fleet is.
//
// Per step it makes a compact Transition (the 165-float state, not the goal window) and sends them in
// TransitionBatch samples of batch_steps consecutive steps, the rest of an episode at its end (about
// 45 ms of play at 700 steps/s: the learner sees steps a little later, the links carry 32x fewer
// samples); per episode an EpisodeStats; once a second an ActorTelemetry. Exploring, it switches to
// newer weights at the next step after they arrive; an evaluation episode plays the weights it began
// with to its end, so that its F1 (EpisodeStats.policy_version) is one version's. Until the learner
// has consumed the job's warm-up steps (weights.env_steps < droq.warmup_steps) exploration actions
// are uniform in [-1, 1]; after that they are sampled from the policy; evaluation episodes use the
// policy's mean and publish no transitions. While no learner reads the job's transitions (none
// matched) the actor waits between episodes.
//
// Episodes run through actors/rollout (the one episode loop, also `pianola eval`'s); weights load
// through the policy registry (common/policy/registry.h), so any registered architecture plays.
//
// Kill it at any moment: only the transitions in flight (at most one batch) are lost.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "actors/worker/sink.h"
#include "common/dds/bus.h"
#include "common/shutdown.h"
#include "common/status.h"

namespace pianola::actor {

struct ActorOptions {
  std::string job_id;
  std::string actor_id;                       // unique per actor; seeds its random stream with the job's seed
  int eval_every = 0;                         // every Nth episode is an evaluation episode (0: never)
  bool eval_only = false;                     // every episode evaluates (no transitions)
  int64_t max_episodes = 0;                   // stop after this many episodes (0: run until shutdown)
  double job_wait_s = 60;                     // give up if the job's JobSpec does not appear within this time
  int batch_steps = kDefaultTransitionBatch;  // transitions per TransitionBatch, 1..kMaxTransitionBatch
  std::function<bool()> stop;                 // optional: true ends the run at the next step, as shutdown does
  // Optional: where exploration steps go and who acts in the warm-up (actors/worker/sink.h; a
  // DAgger collector's). Absent: Transitions on pianola/transitions, uniform warm-up actions.
  std::shared_ptr<EpisodeSink> sink;
};

// Runs until shutdown, max_episodes, or an error (unknown job after job_wait_s, a job whose song or
// hand cannot be built). Logs progress to stderr.
Status run_actor(Bus& bus, const ActorOptions& options, ShutdownSignal& shutdown);

// An actor that takes its job from the scheduler (pianola actor --scheduler): asks for a lease of
// its role, runs run_actor on the granted job until the scheduler moves it to another job (a new
// grant) or revokes the lease, and asks again. Heartbeats come from its LeaseClient's own thread.
// A DAgger collector (collector/, pianola collector --scheduler) is this loop with role kCollector,
// kinds {kDagger} and a sink factory.
struct LeasedActorOptions {
  std::string actor_id;
  int eval_every = 5;                    // every Nth episode evaluates (the learner's target F1 needs evaluations)
  double job_wait_s = 30;                // per grant: how long to wait for the job's JobSpec before asking again
  WorkerRole role = WorkerRole::kActor;  // kActor, or kCollector
  std::vector<JobKind> kinds = {JobKind::kSpecialist};  // the kinds it asks for (its role's)
  // Optional: a fresh sink per grant (ActorOptions::sink); absent: a plain actor's transitions.
  std::function<std::shared_ptr<EpisodeSink>()> make_sink;
};
Status run_leased_actor(Bus& bus, const LeasedActorOptions& options, ShutdownSignal& shutdown);

// splitmix64 of (run seed, job, actor, episode): the seed of one episode's random stream.
uint64_t episode_seed(uint64_t run_seed, const std::string& job_id, const std::string& actor_id, uint64_t episode);

}  // namespace pianola::actor
