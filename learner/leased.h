// A learner that takes its jobs from the scheduler: it asks for a lease of the kinds it takes
// (specialist and dagger jobs by default), resumes the job's checkpoint (from its own checkpoint
// directory or, when another node wrote it, pulled over DDS), trains it with run_learner while its
// LeaseClient heartbeats the progress, reports the result, and asks for the next job.
//
// A dagger job's grant carries dagger.expert_job, learner.algorithm = bc and its queue's dagger.*
// keys: they are merged over the learner's own config (the grant wins) and the job runs with kind
// kDagger (a student trained by behaviour cloning on the collectors' steps). Its progress and
// result report the student's best evaluation F1; a job that spent its trajectory budget without
// reaching its targets ends below_target. A revoked lease stops the job at the next update; shutdown
// checkpoints and gives the lease back (OUTCOME_RELEASED) so that the job resumes at once elsewhere.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "common/dds/bus.h"
#include "common/shutdown.h"
#include "common/status.h"
#include "learner/service.h"

namespace pianola::learner {

struct LeasedLearnerOptions {
  std::string learner_id;                     // the worker id, e.g. "learner@host:pid"
  std::string checkpoint_dir;                 // <dir>/<job>/v<version>.pnl, as run_learner
  std::map<std::string, std::string> config;  // droq.*, bc.*, dagger.*, scene.*, task.* keys for every job
  std::vector<JobKind> kinds = {JobKind::kSpecialist, JobKind::kDagger};  // the kinds it asks for
  int state_dim = 0, action_dim = 0;  // the transition sizes its config's hand gives (LearnerOptions)
  double checkpoint_every_s = 30;
  int publish_every_updates = 50;
  uint32_t max_policy_lag = 50;
  int keep_checkpoints = 3;
  bool save_replay = true;     // LearnerOptions::save_replay
  int64_t max_jobs = 0;        // stop after this many finished jobs (0: until shutdown)
  double pull_timeout_s = 20;  // how long to try pulling a checkpoint this node does not have
  // Called after each job this learner finished (succeeded), with the job id and its report.
  std::function<void(const std::string&, const LearnerReport&)> on_job_done;
};

// Serves jobs until shutdown (or max_jobs). Errors of one job are reported to the scheduler
// (OUTCOME_FAILED with the reason) and the learner goes on; only a failure to create its DDS
// entities is returned.
Status run_leased_learner(Bus& bus, const LeasedLearnerOptions& options, ShutdownSignal& shutdown);

// Makes sure <dir>/<job> holds checkpoint `version` or newer: pulls the newest one over DDS when the
// local newest is older. Returns the version now available locally (0: none), logging what it did.
uint64_t ensure_checkpoint(Bus& bus, const std::string& dir, const std::string& job_id, uint64_t version,
                           double pull_timeout_s);

}  // namespace pianola::learner
