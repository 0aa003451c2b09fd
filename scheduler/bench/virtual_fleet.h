// The virtual workers of `pianola bench scheduler` (hidden verb `bench scheduler-workers`): many
// virtual learners in one process, over one DDS participant, speaking the workers' lease protocol
// with the pieces LeaseClient is made of (common/scheduling/client.h): open_lease_endpoints with a
// `mine` predicate that accepts every worker id of this process, and the same message builders
// (make_lease_request, make_heartbeat, make_job_result) and revocation rule (revokes).
//
// Why not one LeaseClient per virtual worker: a LeaseClient owns a heartbeat thread, two DDS readers
// and three writers; 10,000 of them in one process would be 10,000 threads and 50,000 DDS entities,
// and the benchmark would measure those rather than the scheduler. So what stays here is what a
// fleet in one process needs and LeaseClient does not have: one timer thread driving every worker
// (request, finish and heartbeat timers), and the timing records (request written -> grant received)
// that the coordinator merges (see GrantRecord).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <queue>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <variant>
#include <vector>

#include "common/dds/bus.h"
#include "common/messages.h"
#include "common/scheduling/client.h"
#include "common/status.h"

namespace pianola::scheduler_bench {

using Clock = std::chrono::steady_clock;

// CLOCK_MONOTONIC (steady_clock on Linux) is one clock for every process on the machine, so the
// workers' timestamps can be merged by the coordinator.
inline int64_t mono_ns(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

inline std::chrono::milliseconds ms(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1000)); }

// One grant as a worker saw it: printed as a line on stdout when the process stops.
struct GrantRecord {
  std::string job_id, lease_id;
  uint32_t worker = 0;
  int64_t latency_us = -1;  // request written -> grant received; -1: answers an older request
  int64_t granted_ns = 0, done_ns = 0;
  bool kept = true;  // false: the worker held a lease already and gave this one back
};

// What one worker process sent, from its "summary" line.
struct FleetCounts {
  uint64_t requests = 0, heartbeats = 0, results = 0, revoked = 0, write_errors = 0, cpu_ms = 0;
};

// Parses a worker process's output (VirtualFleet::print_records) into records, and adds its
// summary to `counts`.
void parse_fleet_output(const std::string& text, std::vector<GrantRecord>& records, FleetCounts& counts);

// Many virtual workers multiplexed over one publisher per topic and one subscription per reply topic.
// A timer thread drives them; DDS callbacks only update state and schedule timers.
class VirtualFleet {
 public:
  struct Options {
    std::string tag;  // worker ids are TAG/INDEX
    uint32_t first = 0, count = 0;
    double work_ms = 500, heartbeat_s = 2, request_every_s = 1;
    uint64_t seed = 1;
  };

  VirtualFleet(Bus& bus, Options o);
  ~VirtualFleet() { stop(); }
  VirtualFleet(const VirtualFleet&) = delete;
  VirtualFleet& operator=(const VirtualFleet&) = delete;

  // Opens the lease endpoints, waits up to match_timeout for the scheduler, and starts the fleet.
  Status start(std::chrono::milliseconds match_timeout);
  void stop();

  // After stop(): one "grant ..." line per grant and one "summary ..." line, on stdout.
  void print_records() const;

 private:
  // One virtual learner's lease, as the process tracks it.
  struct Worker {
    std::string id;
    std::string lease_id, job_id;  // empty while it asks for work
    Clock::time_point granted_at{};
    uint64_t epoch = 0;     // bumped on every change of state: timers of an older state are stale
    uint64_t requests = 0;  // LeaseRequests sent (the sequence number in request ids)
    std::vector<std::pair<uint64_t, Clock::time_point>> asked;  // recent unanswered requests: seq, when
  };
  enum class Kind { kRequest, kFinish, kHeartbeat };
  struct Timer {
    Clock::time_point at;
    uint32_t worker;
    Kind kind;
    uint64_t epoch;
    bool operator>(const Timer& o) const { return at > o.at; }
  };
  using Outgoing = std::variant<LeaseRequest, Heartbeat, JobResult>;

  std::optional<uint32_t> index_of(const std::string& worker_id) const;
  JobResult result(const Worker& w, JobOutcome outcome, const std::string& lease_id, const std::string& job_id) const;
  void on_grant(const LeaseGrant& g);
  void on_revocation(const LeaseRevocation& r);
  void ask(uint32_t i, Clock::time_point now);
  void fire(const Timer& t, Clock::time_point now);
  Status write(const LeaseRequest& r) { return lease_.requests.write(r); }
  Status write(const Heartbeat& h) { return lease_.heartbeats.write(h); }
  Status write(const JobResult& r) { return lease_.results.write(r); }
  void loop();

  Bus& bus_;
  const Options o_;
  const std::vector<JobKind> kinds_ = {JobKind::kSpecialist};
  scheduler::LeaseEndpoints lease_;
  std::thread thread_;

  std::mutex mu_;
  std::condition_variable cv_;
  // Guarded by mu_:
  bool stopping_ = false;
  std::mt19937_64 rng_;  // seeded from (run seed, first worker index): a process replays its choices
  std::vector<Worker> workers_;
  std::priority_queue<Timer, std::vector<Timer>, std::greater<Timer>> timers_;
  std::vector<Outgoing> outbox_;
  std::vector<GrantRecord> records_;
  std::vector<size_t> record_of_;  // by worker: the record of its current lease
  uint64_t requests_sent_ = 0, heartbeats_sent_ = 0, results_sent_ = 0, releases_sent_ = 0, revoked_ = 0;
  uint64_t write_errors_ = 0;  // written by the timer thread only
};

}  // namespace pianola::scheduler_bench
