// The specialist learner process: owns one job (a song clip), announces it on pianola/jobs, trains
// DroQ on the transitions actors publish for it, publishes versioned policy weights, writes and
// publishes checkpoints, and reports telemetry. Restarted on the same checkpoint directory, it
// resumes from the newest valid checkpoint (steps, optimizer, temperature) with no manual step.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include "common/dds/bus.h"
#include "common/messages.h"
#include "common/shutdown.h"
#include "common/status.h"

namespace pianola::learner {

struct LearnerOptions {
  std::string job_id;
  // kSpecialist: DroQ (or any replay algorithm) on actors' transitions. kDagger: a student
  // (learner.algorithm = bc) on collectors' LabelledSteps (collector/), whose config holds the
  // job's dagger.* keys (common/dagger_config.h); it succeeds when a student episode reaches the
  // target return and a recorder has every trajectory, and spends its budget at
  // dagger.max_trajectories.
  JobKind kind = JobKind::kSpecialist;
  std::string learner_id;  // e.g. "learner@host:pid"
  Song song;
  uint32_t clip_index = 0;
  uint64_t seed = 1;
  std::string checkpoint_dir;     // checkpoints go to <dir>/<job_id>/v<version>.pnl
  uint64_t step_budget = 100000;  // env steps (transitions trained on) before the job is done
  uint64_t update_budget = 0;     // also done after this many updates (cumulative over resumes; 0: none)
  double target_f1 = 0;           // also done when an evaluation episode reaches this F1 (0: off)
  double checkpoint_every_s = 30;
  int publish_every_updates = 50;  // weights are also published once when training starts
  uint32_t max_policy_lag = 50;    // transitions from weights older than this many versions are dropped
  int keep_checkpoints = 3;        // files kept per job on disk
  // Also save the replay buffer after each checkpoint, to <dir>/<job_id>/replay.bin (one file, the
  // newest), and restore it on resume, so that a resumed job trains on its old transitions too.
  // Costs a write of 1485 bytes per stored transition (reference task) at a checkpoint, skipped
  // while the last one is recent (at most ~10% of the training thread's time; service.cpp).
  bool save_replay = true;
  std::map<std::string, std::string> config;  // droq.*, scene.*, task.* keys (effective config)
  // The job's transition sizes: the hand's (env::transition_dims of the config's scene), announced
  // in the JobSpec and checked on every transition. Required (> 0).
  int state_dim = 0;
  int action_dim = 0;
  // Optional, called from the training thread: `stop` before every update (true: checkpoint and
  // return, as on shutdown); `on_progress` about once a second.
  std::function<bool()> stop;
  std::function<void(const struct LearnerProgress&)> on_progress;
};

// What a learner has done so far (LearnerOptions::on_progress).
struct LearnerProgress {
  uint64_t env_steps = 0;           // cumulative over resumes
  float best_eval_f1 = 0;           // best evaluation F1 seen by this run (0 before the first); a
                                    // dagger job's: its student's, kept across resumes
  uint64_t checkpoint_version = 0;  // newest checkpoint written or resumed (0: none)
};

struct LearnerReport {
  uint64_t env_steps = 0, updates = 0, version = 0, checkpoint_version = 0;
  uint64_t dropped = 0;  // transitions refused: other clip, stale policy, invalid
  bool resumed = false;
  int64_t replay_restored = 0;  // transitions restored from the replay file on resume (0: none)
  double best_eval_f1 = -1, last_eval_f1 = -1, last_return = 0;
  double idle_fraction = 0;              // share of the time since the warm-up ended spent waiting for data
  double updates_per_insert = 0;         // achieved: this run's updates per transition after the warm-up
  double target_updates_per_insert = 0;  // configured (droq.updates_per_step)
  std::string collection;                // "held" or "unthrottled" (learner.collection)
  std::string checkpoint_path;
  bool reached_target = false;
  bool budget_spent = false;  // stopped by the step or update budget (not by a signal or options.stop)
  // The run's budgets and target, as given (LearnerOptions), so that every report states them.
  uint64_t step_budget = 0, update_budget = 0;
  double target_f1 = 0;
  // Dagger jobs (kind kDagger): the collection's account (learner/dagger_tracker.h).
  bool dagger = false;
  uint64_t trajectories = 0, expert_trajectories = 0, recorded = 0, unrecorded = 0;
  double expert_return = 0, target_return = 0, best_student_return = 0;
  float best_student_f1 = 0, best_student_eval_f1 = 0, expert_f1 = 0;
  double target_f1_dagger = 0;  // the student's evaluation F1 target (dagger.target_f1_fraction x expert F1)
};

// What a finished run amounts to: "succeeded" (target reached), "below_target" (a budget spent
// below a target > 0), "budget_spent" (no target: the budget was the goal), "stopped" (a signal or
// options.stop before either).
const char* run_outcome(const LearnerReport& r);

// Runs until the step budget or target F1 is reached, or shutdown or options.stop() (then it writes
// a checkpoint before returning; the report tells which by reached_target / env_steps).
Result<LearnerReport> run_learner(Bus& bus, const LearnerOptions& options, ShutdownSignal& shutdown);

// The newest checkpoint file in <dir>/<job_id>/ that decodes and verifies, or not_found. Corrupt
// files are skipped with a log line naming them.
Result<std::string> latest_checkpoint(const std::string& dir, const std::string& job_id);

}  // namespace pianola::learner
