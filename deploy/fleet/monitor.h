// What `pianola monitor` knows about a fleet, built only from what the fleet publishes anyway
// (learner, actor and scheduler telemetry, episode statistics, heartbeats): the monitor subscribes,
// it never writes, so starting or stopping it changes nothing in the fleet.
//
// MonitorModel is fed samples (from DDS callbacks; it locks internally) and renders either a
// terminal screen or a JSON snapshot. Entries not heard from for kStaleS are shown as stale and are
// forgotten after kForgetS.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include "common/messages.h"

namespace pianola {

inline constexpr double kStaleS = 10;
inline constexpr double kForgetS = 120;
inline constexpr size_t kHistory = 40;  // points per sparkline

// "▁▂▃▄▅▆▇█" for the values, scaled to [lo, hi] (lo == hi: the values' own range). Non-finite
// values print as a space.
std::string sparkline(const std::deque<float>& values, std::optional<float> lo = std::nullopt,
                      std::optional<float> hi = std::nullopt);

enum class MonitorSort { kJob, kF1, kStepsPerS, kLag };
const char* sort_name(MonitorSort s);

struct MonitorView {
  MonitorSort sort = MonitorSort::kJob;
  std::string focus;  // a job id: show only it, with its actors; empty: all jobs
  int width = 120;    // terminal columns
};

class MonitorModel {
 public:
  void on(const LearnerTelemetry& t, double now);
  void on(const ActorTelemetry& t, double now);
  void on(const EpisodeStats& e, double now);
  void on(const SchedulerTelemetry& t, double now);
  void on(const Heartbeat& h, double now);

  // Job ids in the order of `sort` (what the focus keys count through).
  std::vector<std::string> jobs(MonitorSort sort, double now);
  std::string render(const MonitorView& view, double now);
  std::string json(double now);

 private:
  struct Job {
    std::optional<LearnerTelemetry> learner;
    double learner_seen = 0;
    std::deque<float> eval_f1, f1, returns;  // per episode, newest last
    uint64_t episodes = 0, eval_episodes = 0;
    double episode_seen = 0;
  };
  struct Actor {
    ActorTelemetry last;
    double seen = 0;
  };
  struct Worker {
    WorkerRole role = WorkerRole::kLearner;
    std::string host;
    double seen = 0;
  };
  void forget(double now);  // callers hold mu_
  double job_steps_per_s(const std::string& job, double now) const;
  // The mean share of time the job's live actors were held back by its learner's credit.
  double job_held(const std::string& job, double now) const;
  uint32_t job_actors(const std::string& job, double now) const;
  std::vector<std::string> sorted_jobs(MonitorSort sort, double now) const;

  std::mutex mu_;
  std::map<std::string, Job> jobs_;
  std::map<std::string, Actor> actors_;
  std::map<std::string, Worker> workers_;
  std::optional<SchedulerTelemetry> scheduler_;
  double scheduler_seen_ = 0;
};

}  // namespace pianola
