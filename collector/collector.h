// The DAgger collector process: an actor (actors/worker/actor.h) on a `dagger` job whose
// exploration steps go through a DaggerSink (collector/dagger_sink.h): it pulls the clip's expert
// over DDS, lets it act for the warm-up, then runs the student the job's learner trains (a `bc`
// learner) and relabels every visited state with the expert's action for that learner and for the
// recorder. Stateless like an actor: kill it and only its unacknowledged trajectories are lost.
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/bus.h"
#include "common/shutdown.h"
#include "common/status.h"

namespace pianola::collector {

struct CollectorOptions {
  std::string job_id;
  std::string collector_id;  // unique per collector; seeds its random stream with the job's seed
  int eval_every = 5;        // every Nth episode evaluates the student's mean action (EpisodeStats)
  int64_t max_episodes = 0;  // stop after this many (0: until shutdown)
  double job_wait_s = 60;    // give up if the job's JobSpec does not appear within this time
};

// Runs until shutdown, max_episodes or an error (no expert, an expert below the floor, a job
// without dagger.expert_job): the error says which.
Status run_collector(Bus& bus, const CollectorOptions& options, ShutdownSignal& shutdown);

// A collector that takes its jobs from the scheduler (pianola collector --scheduler): the leased
// actor loop (actor::run_leased_actor) with role kCollector, kinds {kDagger} and a fresh DaggerSink
// per grant. The scheduler points it at a running dagger job (the fewest collectors first) and
// moves it when that job ends; an error of one job (its expert refused, say) is logged and it asks
// again. Runs until shutdown.
struct LeasedCollectorOptions {
  std::string collector_id;
  int eval_every = 5;      // every Nth episode evaluates the student's mean action
  double job_wait_s = 30;  // per grant: how long to wait for the job's JobSpec before asking again
};
Status run_leased_collector(Bus& bus, const LeasedCollectorOptions& options, ShutdownSignal& shutdown);

}  // namespace pianola::collector
