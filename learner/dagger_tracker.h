// The student learner's view of a DAgger job (learner.algorithm = bc on a dagger job): which
// trajectories the collectors finished, what the expert and the student earned, when the student
// is good enough (a student episode's return >= dagger.target_return_fraction x the mean return of
// the expert's warm-up episodes, and a student evaluation episode's F1 >= dagger.target_f1_fraction
// x the expert's F1 as the collectors measured it), when the budget (dagger.max_trajectories) is spent, and which
// trajectories a recorder has not yet acknowledged (the job succeeds only once it has them all,
// with dagger.require_recorder). Thread-safe (one mutex): DDS callbacks record and acknowledge,
// the training thread asks.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <string>

#include "common/dagger_config.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola::learner {

class DaggerTracker {
 public:
  explicit DaggerTracker(DaggerConfig config) : config_(std::move(config)) {}

  const DaggerConfig& config() const { return config_; }

  // The last chunk of a trajectory (chunk.last): counted once per trajectory id.
  void record(const LabelledSteps& last_chunk);
  // A student evaluation episode (the collectors' eval episodes: the student's mean action).
  void record_eval(float f1);
  // A collector's verdict on the expert: a refusal ends the job (refusal() says why).
  void record_verdict(const ExpertVerdict& v);
  std::string refusal() const;
  // A recorder's receipt.
  void acknowledge(const DatasetAck& ack);

  struct Snapshot {
    uint64_t trajectories = 0;         // finished trajectories received (expert + student)
    uint64_t expert_trajectories = 0;  // of which the expert acted (warm-up)
    double expert_return = 0;          // mean return of those (0 before the first)
    double target_return = 0;          // target_return_fraction x expert_return
    double best_student_return = 0;    // best return of a student episode (0 before the first)
    float best_student_f1 = 0;         // best F1 of a student exploration episode
    float best_student_eval_f1 = 0;    // best F1 of a student evaluation episode
    double target_f1 = 0;              // target_f1_fraction x expert_f1
    float expert_f1 = 0;               // the expert's F1 as its collectors measured it
    bool reached_return = false;       // a student episode reached the target return
    bool reached = false;              // and the F1 target (when on): the job's success
    uint64_t unrecorded = 0;           // received and not acknowledged by a recorder
    uint64_t recorded = 0;             // acknowledged by a recorder (the recorder's count)
  };
  Snapshot snapshot() const;
  // A student episode reached the target return.
  bool reached() const;
  // The trajectory budget is spent (dagger.max_trajectories received).
  bool budget_spent() const;
  // Nothing received is missing from the recorder (always true without require_recorder).
  bool all_recorded() const;
  // The counts a checkpoint keeps ("dagger.*" metadata keys), so that a resumed learner goes on
  // counting toward the budget and the target (the unacknowledged ids are not kept: after a resume
  // only new trajectories are waited for; the collectors resend the old ones to the recorder anyway).
  std::map<std::string, std::string> to_metadata() const;
  // From a checkpoint's metadata; absent keys leave the counts at zero, malformed ones are an error.
  Status restore(const std::map<std::string, std::string>& metadata);
  // Waits up to `timeout` for all_recorded(); returns it.
  bool wait_all_recorded(std::chrono::milliseconds timeout) const;

 private:
  const DaggerConfig config_;
  mutable std::mutex mu_;
  mutable std::condition_variable recorded_cv_;
  std::set<std::string> seen_, unacked_, acked_;
  std::string refusal_;
  Snapshot s_;
  double expert_return_sum_ = 0;
  void update_reached_locked();
};

}  // namespace pianola::learner
