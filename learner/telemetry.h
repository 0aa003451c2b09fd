// What the learner service measures between two telemetry messages, shared by every algorithm:
// the algorithm's named stats over a window of updates (TelemetryWindow), the policy lag of the
// transitions taken in (LagMeter), and the episodes the actors report (EvalTracker).
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "common/messages.h"
#include "learner/algorithm.h"

namespace pianola::learner {

// The stats of the updates since the last reset(), each reduced by its Stat::reduce (mean over the
// updates that reported it, or the last value; 0 for a stat not seen in the window). Stat names
// keep their first-seen order. Not thread-safe: the training thread's.
class TelemetryWindow {
 public:
  void add(const std::vector<Stat>& stats);
  void reset();
  uint64_t updates() const { return updates_; }
  // The reduced value of `name`, or 0 when no update of the window reported it.
  float value(const std::string& name) const;
  // Sets LearnerTelemetry's algorithm fields (critic_loss, actor_loss, q_mean, temperature) from the
  // stats of the same names; fields no stat names are 0.
  void fill(LearnerTelemetry& t) const;
  // ", name value" for every stat that has no LearnerTelemetry field (for the log line); "" if none.
  std::string off_wire_summary() const;

 private:
  struct Entry {
    std::string name;
    Stat::Reduce reduce = Stat::Reduce::kMean;
    double sum = 0;
    uint64_t count = 0;
    float last = 0;
  };
  float reduced(const Entry& e) const;
  std::vector<Entry> entries_;
  uint64_t updates_ = 0;
};

// The mean policy lag (current weights version minus the transition's) of the transitions taken in
// since the last take_mean(). Thread-safe: DDS callbacks add, the training thread takes.
class LagMeter {
 public:
  void add(uint64_t lag);
  // The mean since the last call (0 when none), and restarts the window.
  float take_mean();

 private:
  std::mutex mu_;
  double sum_ = 0;
  uint64_t n_ = 0;
};

// The episodes actors report for the job: the last and best evaluation F1 and the last training
// return. Thread-safe: DDS callbacks record, the training thread reads.
class EvalTracker {
 public:
  struct Snapshot {
    double last_eval_f1 = -1, best_eval_f1 = -1;  // -1 before the first evaluation episode
    double last_return = 0;
  };
  void record(const EpisodeStats& e);
  Snapshot snapshot() const;
  // True when target_f1 > 0 and the last evaluation episode reached it.
  bool reached(double target_f1) const;

 private:
  mutable std::mutex mu_;
  Snapshot s_;
};

}  // namespace pianola::learner
