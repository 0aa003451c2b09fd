// The coordinator of `pianola bench scheduler`: per fleet size, it starts the worker processes
// (virtual_fleet.h), submits the rounds' queues to the scheduler, waits until the database says
// every job succeeded, and merges the workers' records into a SizeReport checked against the
// database (nothing lost, nothing granted twice).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <map>
#include <mutex>
#include <string>
#include <sys/types.h>
#include <thread>
#include <utility>
#include <vector>

#include "common/dds/bus.h"
#include "common/process.h"
#include "common/status.h"
#include "scheduler/bench/virtual_fleet.h"
#include "scheduler/store.h"

namespace pianola::scheduler_bench {

inline constexpr uint32_t kJobsPerRound = 2089;

struct Config {
  std::vector<uint32_t> sizes;
  uint32_t processes = 2, rounds = 3;
  double work_ms = 500, heartbeat_s = 2, request_every_s = 1, round_timeout_s = 300;
  uint64_t seed = 1;
};

struct Round {
  std::string queue_id;
  double grants_per_s = 0;   // middle 80% of the round's grants
  double seconds = 0;        // first grant to last result
  double submit_ms = 0;      // the 2,089-clip submission, written to answered (durable)
  int64_t submitted_ns = 0;  // when it was answered
  uint64_t rss_kb_end = 0, db_bytes_end = 0;
};

struct SizeReport {
  uint32_t workers = 0, processes = 0;
  std::vector<Round> rounds;
  uint64_t grants = 0, extra_grants = 0, unknown_latency = 0;
  double p50_ms = 0, p99_ms = 0, max_ms = 0;
  double grants_per_s = 0;  // mean over rounds
  uint64_t requests = 0, heartbeats = 0, results = 0, revoked = 0, write_errors = 0;
  uint64_t rss_kb_start = 0, rss_kb_peak = 0, rss_kb_end = 0;
  // CPU while this fleet size ran, in cores (CPU seconds / wall seconds): is the box the limit?
  double seconds = 0, scheduler_cores = 0, workers_cores = 0;
  uint64_t workers_cpu_ms = 0;
  // Checks (all 0 when the scheduler kept its promises).
  uint64_t lost = 0;            // jobs of the round's queues not succeeded
  uint64_t duplicated = 0;      // jobs held by two workers at the same time
  uint64_t lease_mismatch = 0;  // jobs whose leases in the database differ from the grants workers saw
  uint64_t expired = 0;         // lease expirations recorded in the database
  std::string error;
};

// Bytes of the database file with its WAL and shared-memory files.
uint64_t db_bytes(const std::string& db);

// Samples the scheduler's RSS every 250 ms on a thread of its own.
class RssSampler {
 public:
  explicit RssSampler(pid_t pid) : pid_(pid), thread_([this] { run(); }) {}
  ~RssSampler() {
    {
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  // Samples taken so far (kB), oldest first.
  size_t size() const {
    std::lock_guard lock(mu_);
    return samples_.size();
  }
  // Peak and last of the samples [from, end).
  std::pair<uint64_t, uint64_t> peak_last(size_t from) const {
    std::lock_guard lock(mu_);
    uint64_t peak = 0, last = 0;
    for (size_t i = from; i < samples_.size(); ++i) peak = std::max(peak, samples_[i]), last = samples_[i];
    return {peak, last};
  }

 private:
  void run() {
    std::unique_lock lock(mu_);
    while (!stopping_) {
      lock.unlock();
      const uint64_t kb = process_rss_kb(pid_);
      lock.lock();
      if (kb > 0) samples_.push_back(kb);
      cv_.wait_for(lock, std::chrono::milliseconds(250), [this] { return stopping_; });
    }
  }
  const pid_t pid_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<uint64_t> samples_;  // guarded by mu_
  bool stopping_ = false;          // guarded by mu_
  std::thread thread_;             // last: starts once the rest exists
};

class Coordinator {
 public:
  Coordinator(const Config& c, const BusOptions& bo, std::string dir, Bus& bus, ChildProcess& scheduler,
              scheduler::Store& store)
      : c_(c), bo_(bo), dir_(std::move(dir)), bus_(bus), scheduler_(scheduler), store_(store), rss_(scheduler.pid()) {}

  // One fleet size: n virtual workers over c.processes processes, c.rounds rounds.
  SizeReport run_size(uint32_t n);

  // Every grant as a CSV line (fleet size, job, lease, worker, latency us, granted ns, done ns, kept).
  void write_records_to(FILE* f) { records_csv_ = f; }

 private:
  // Starts the worker processes of fleet size n; `ready` gets the file each creates once matched.
  Status spawn_workers(uint32_t n, uint32_t processes, std::vector<ChildProcess>& procs,
                       std::vector<std::string>& ready);
  // One round: a fresh queue of kJobsPerRound clips, until the database says each job is done.
  Result<Round> run_round(uint32_t n, uint32_t k);
  // Stops the worker processes; returns their grant records and adds their counts to `r`.
  std::vector<GrantRecord> stop_workers(std::vector<ChildProcess>& procs, SizeReport& r);
  void write_csv(uint32_t n, const std::vector<GrantRecord>& records, const SizeReport& r);
  using GrantsByJob = std::map<std::string, std::vector<const GrantRecord*>>;
  // Latencies and rates per round from the workers' records, then check_against_store.
  void analyse(const std::vector<GrantRecord>& records, SizeReport& r);
  // Against the database: every job of these queues succeeded, leased exactly as often as the
  // workers saw grants, and held by one worker at a time.
  void check_against_store(const GrantsByJob& by_job, SizeReport& r);

  const Config& c_;
  const BusOptions bo_;
  const std::string dir_;
  Bus& bus_;
  ChildProcess& scheduler_;
  scheduler::Store& store_;
  FILE* records_csv_ = nullptr;
  RssSampler rss_;
};

}  // namespace pianola::scheduler_bench
