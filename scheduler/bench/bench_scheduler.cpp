// `pianola bench scheduler`: the scheduler daemon at fleet scale. The real `pianola scheduler` runs
// as a child process on a temporary database; for each fleet size, a few worker processes (hidden verb
// `bench scheduler-workers`) each play many virtual learners over one DDS participant, speaking the
// lease protocol as LeaseClient does: ask, hold the lease for a short random work time while
// heartbeating, report success, ask again. Every fleet size works through fresh queues of 2,089
// clips. Reported: lease grants/s, grant latency (request written -> grant received), the
// scheduler's RSS over time and the database size; checked afterwards against the database and the
// workers' own records: no job lost, none granted twice.
//
// Baseline, measured in the same run on the same disk: raw SQLite durable commits/s (WAL,
// synchronous=FULL, one small UPDATE per BEGIN IMMEDIATE..COMMIT), i.e. what a grant costs when
// every grant commits alone; measured before and after the fleets (a shared disk drifts), grants/s
// is printed as a ratio of the mean.
#include <algorithm>
#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <queue>
#include <random>
#include <signal.h>
#include <sqlite3.h>
#include <sstream>
#include <thread>
#include <unistd.h>
#include <variant>

#include "common/music/builtin.h"
#include "common/music/trajectory.h"
#include "scheduler/bench/bench_scheduler.h"
#include "common/cli/args.h"
#include "common/dds/bus.h"
#include "common/json.h"
#include "common/process.h"
#include "common/shutdown.h"
#include "common/dds/topics.h"
#include "common/scheduling/client.h"
#include "scheduler/store.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr uint32_t kJobsPerRound = 2089;
// Domain of the benchmark's private fleet unless --domain or PIANOLA_DOMAIN say otherwise: a fleet of
// 10,000 virtual workers must not meet a real scheduler.
constexpr uint32_t kDefaultDomain = 77;

constexpr const char* kUsage =
    "usage: pianola bench scheduler [--workers 100,1000,10000] [--processes K] [--rounds R] [--json]\n"
    "\n"
    "Runs `pianola scheduler` on a temporary database and, per fleet size, K processes of virtual\n"
    "learners (one DDS participant each) that lease, heartbeat and finish jobs as real learners do,\n"
    "against R fresh queues of 2,089 clips. Reports lease grants/s, p50/p99 grant latency, the\n"
    "scheduler's RSS and the database size, and checks that no job was lost or granted twice.\n"
    "Baseline: raw SQLite durable commits/s (WAL, synchronous=FULL) on the same disk, measured before\n"
    "and after the fleets in this run; grants/s is printed as a ratio of their mean.\n"
    "Targets: >= 1,000 grants/s and p99 < 20 ms at 1,000 workers, flat memory, nothing lost or\n"
    "duplicated. Runs on DDS domain 77 unless --domain (or PIANOLA_DOMAIN) says otherwise.\n";

const std::vector<FlagSpec> kFlags = {
    {"workers", true, "fleet sizes, comma-separated (default 100,1000,10000)"},
    {"processes", true, "worker processes per fleet size (default 2)"},
    {"rounds", true, "queues of 2,089 clips per fleet size (default 3)"},
    {"work-ms", true, "mean time a lease is held, uniform in [0, 2x] (default 500)"},
    {"heartbeat-s", true, "heartbeat period of each virtual worker (default 2, a LeaseClient's idle period)"},
    {"request-every-s", true, "how often an idle virtual worker asks again (default 1, as LeaseClient)"},
    {"batch", true, "the scheduler's --batch (default: its own; 1: every Store call commits alone)"},
    {"round-timeout", true, "seconds a round may take before the benchmark gives up (default 300)"},
    {"seed", true, "seed of the work times and heartbeat phases (default 1)"},
    {"keep", false, "keep the temporary directory (database, logs) and print its path"},
    {"records", true, "write every grant as a CSV line to this file (for analysis)"},
    {"json", false, "print one JSON object"},
    {"help", false, "show this help"},
};

const std::vector<FlagSpec> kWorkerFlags = {
    {"tag", true, "worker ids are TAG/INDEX"},
    {"first", true, "index of the first virtual worker"},
    {"count", true, "virtual workers in this process"},
    {"work-ms", true, ""},
    {"heartbeat-s", true, ""},
    {"request-every-s", true, ""},
    {"seed", true, ""},
    {"ready-file", true, "created once the process matched the scheduler"},
};

int fail(const char* who, const Status& st) {
  std::fprintf(stderr, "pianola bench %s: %s\n", who, st.message().c_str());
  return st.code() == ErrorCode::kInvalidArgument ? 2 : 1;
}

// CLOCK_MONOTONIC (steady_clock on Linux) is one clock for every process on the machine, so the
// workers' timestamps can be merged by the coordinator.
int64_t mono_ns(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

std::chrono::milliseconds ms(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1000)); }

// ---- the virtual workers (hidden verb `bench scheduler-workers`) -----------------------------------

// One virtual learner's lease, as the process tracks it.
struct VirtualWorker {
  std::string id;
  std::string lease_id, job_id;  // empty while it asks for work
  Clock::time_point granted_at{};
  uint64_t epoch = 0;     // bumped on every change of state: timers of an older state are stale
  uint64_t requests = 0;  // LeaseRequests sent (the sequence number in request ids)
  std::vector<std::pair<uint64_t, Clock::time_point>> asked;  // recent unanswered requests: seq, when
};

// One grant as a worker saw it: printed as a line on stdout when the process stops.
struct GrantRecord {
  std::string job_id, lease_id;
  uint32_t worker = 0;
  int64_t latency_us = -1;  // request written -> grant received; -1: answers an older request
  int64_t granted_ns = 0, done_ns = 0;
  bool kept = true;  // false: the worker held a lease already and gave this one back
};

// Many virtual workers multiplexed over one publisher per topic and one subscription per reply topic.
// A timer thread drives them; DDS callbacks only update state and schedule timers.
class VirtualFleet {
 public:
  struct Options {
    std::string tag;
    uint32_t first = 0, count = 0;
    double work_ms = 500, heartbeat_s = 2, request_every_s = 1;
    uint64_t seed = 1;
  };

  VirtualFleet(Bus& bus, Options o) : bus_(bus), o_(std::move(o)), rng_(o_.seed * 1000003 + o_.first) {
    workers_.resize(o_.count);
    record_of_.resize(o_.count);
    for (uint32_t i = 0; i < o_.count; ++i) workers_[i].id = o_.tag + "/" + std::to_string(o_.first + i);
  }
  ~VirtualFleet() { stop(); }

  Status start(std::chrono::milliseconds match_timeout) {
    auto e = scheduler::open_lease_endpoints(
        bus_, [this](const std::string& worker_id) { return index_of(worker_id).has_value(); },
        [this](const LeaseGrant& g) { on_grant(g); }, [this](const LeaseRevocation& r) { on_revocation(r); });
    if (!e.ok()) return e.status();
    lease_ = std::move(e).value();
    if (!lease_.requests.wait_for_readers(1, match_timeout) || !lease_.results.wait_for_readers(1, match_timeout) ||
        !lease_.grants.wait_for_writers(1, match_timeout))
      return timeout_error("no scheduler matched on domain " + std::to_string(bus_.options().domain));
    // A fleet that starts over one request period, as real learners do: first requests and heartbeat
    // phases spread at random.
    const auto now = Clock::now();
    {
      std::lock_guard lock(mu_);
      std::uniform_real_distribution<double> u(0, 1);
      for (uint32_t i = 0; i < o_.count; ++i) {
        timers_.push({now + ms(u(rng_) * o_.request_every_s), i, Kind::kRequest, 0});
        timers_.push({now + ms(u(rng_) * o_.heartbeat_s), i, Kind::kHeartbeat, 0});
      }
    }
    thread_ = std::thread([this] { loop(); });
    return Status::success();
  }

  void stop() {
    lease_.grants = Subscription();
    lease_.revocations = Subscription();
    {
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

  // After stop(): one "grant ..." line per grant and one "summary ..." line.
  void print_records() const {
    for (const GrantRecord& r : records_)
      std::printf("grant %s %s %u %lld %lld %lld %d\n", r.job_id.c_str(), r.lease_id.c_str(), r.worker,
                  static_cast<long long>(r.latency_us), static_cast<long long>(r.granted_ns),
                  static_cast<long long>(r.done_ns), r.kept ? 1 : 0);
    std::printf(
        "summary requests=%llu heartbeats=%llu results=%llu releases=%llu revoked=%llu write_errors=%llu cpu_ms=%llu\n",
        ull(requests_sent_), ull(heartbeats_sent_), ull(results_sent_), ull(releases_sent_), ull(revoked_),
        ull(write_errors_), ull(static_cast<uint64_t>(process_cpu_s(getpid()) * 1000)));
  }

 private:
  enum class Kind { kRequest, kFinish, kHeartbeat };
  struct Timer {
    Clock::time_point at;
    uint32_t worker;
    Kind kind;
    uint64_t epoch;
    bool operator>(const Timer& o) const { return at > o.at; }
  };
  using Outgoing = std::variant<LeaseRequest, Heartbeat, JobResult>;

  static unsigned long long ull(uint64_t v) { return static_cast<unsigned long long>(v); }

  // The local index of a worker id of this process, or nullopt.
  std::optional<uint32_t> index_of(const std::string& worker_id) const {
    if (worker_id.size() <= o_.tag.size() + 1 || worker_id.compare(0, o_.tag.size(), o_.tag) != 0 ||
        worker_id[o_.tag.size()] != '/')
      return std::nullopt;
    uint32_t global = 0;
    const char* b = worker_id.data() + o_.tag.size() + 1;
    const char* e = worker_id.data() + worker_id.size();
    auto [p, ec] = std::from_chars(b, e, global);
    if (ec != std::errc() || p != e || global < o_.first || global - o_.first >= o_.count) return std::nullopt;
    return global - o_.first;
  }

  JobResult result(const VirtualWorker& w, JobOutcome outcome, const std::string& lease_id,
                   const std::string& job_id) const {
    JobResult r;
    r.lease_id = lease_id;
    r.job_id = job_id;
    r.worker_id = w.id;
    r.outcome = outcome;
    r.final_f1 = outcome == JobOutcome::kSucceeded ? 0.9f : 0.0f;
    r.env_steps = outcome == JobOutcome::kSucceeded ? music::kClipSteps : 0;
    if (outcome == JobOutcome::kReleased) r.reason = "an extra grant: the worker holds a lease already";
    return r;
  }

  void on_grant(const LeaseGrant& g) {
    const auto now = Clock::now();
    const auto i = index_of(g.worker_id);
    {
      std::lock_guard lock(mu_);
      VirtualWorker& w = workers_[*i];
      if (w.lease_id == g.lease_id) return;  // a repeated grant
      GrantRecord rec{g.job_id, g.lease_id, o_.first + *i, -1, mono_ns(now), 0, true};
      const auto hash = g.request_id.rfind('#');
      uint64_t seq = 0;
      if (hash != std::string::npos)
        std::from_chars(g.request_id.data() + hash + 1, g.request_id.data() + g.request_id.size(), seq);
      for (const auto& [s, at] : w.asked)
        if (s == seq) rec.latency_us = std::chrono::duration_cast<std::chrono::microseconds>(now - at).count();
      if (!w.lease_id.empty()) {
        // Two of its requests were both answered: give the extra lease back, as LeaseClient does.
        rec.kept = false;
        rec.done_ns = rec.granted_ns;
        outbox_.emplace_back(result(w, JobOutcome::kReleased, g.lease_id, g.job_id));
        ++releases_sent_;
      } else {
        w.lease_id = g.lease_id;
        w.job_id = g.job_id;
        w.granted_at = now;
        w.asked.clear();
        ++w.epoch;
        std::uniform_real_distribution<double> work(0, 2 * o_.work_ms);
        timers_.push(
            {now + std::chrono::microseconds(static_cast<int64_t>(work(rng_) * 1000)), *i, Kind::kFinish, w.epoch});
        record_of_[*i] = records_.size();
      }
      records_.push_back(std::move(rec));
    }
    cv_.notify_one();
  }

  void on_revocation(const LeaseRevocation& r) {
    const auto i = index_of(r.worker_id);
    {
      std::lock_guard lock(mu_);
      VirtualWorker& w = workers_[*i];
      if (w.lease_id.empty() || (r.lease_id != w.lease_id && !(r.lease_id.empty() && r.job_id == w.job_id))) return;
      ++revoked_;
      w.lease_id.clear();
      w.job_id.clear();
      ++w.epoch;
      timers_.push({Clock::now(), *i, Kind::kRequest, w.epoch});
    }
    cv_.notify_one();
  }

  // Under mu_: a LeaseRequest for worker i into the outbox, and a timer to ask again.
  void ask(uint32_t i, Clock::time_point now) {
    VirtualWorker& w = workers_[i];
    LeaseRequest req;
    req.request_id = w.id + "#" + std::to_string(++w.requests);
    req.worker_id = w.id;
    req.role = WorkerRole::kLearner;
    req.kinds = {JobKind::kSpecialist};
    req.slots = 1;
    req.host = "bench";
    if (w.asked.size() >= 8) w.asked.erase(w.asked.begin());
    w.asked.emplace_back(w.requests, now);
    outbox_.emplace_back(std::move(req));
    ++requests_sent_;
    timers_.push({now + ms(o_.request_every_s), i, Kind::kRequest, w.epoch});
  }

  // Under mu_.
  void fire(const Timer& t, Clock::time_point now) {
    VirtualWorker& w = workers_[t.worker];
    switch (t.kind) {
      case Kind::kRequest:
        if (t.epoch == w.epoch && w.lease_id.empty()) ask(t.worker, now);
        return;
      case Kind::kFinish:
        if (t.epoch != w.epoch || w.lease_id.empty()) return;
        outbox_.emplace_back(result(w, JobOutcome::kSucceeded, w.lease_id, w.job_id));
        ++results_sent_;
        records_[record_of_[t.worker]].done_ns = mono_ns(now);
        w.lease_id.clear();
        w.job_id.clear();
        ++w.epoch;
        ask(t.worker, now);
        return;
      case Kind::kHeartbeat: {
        Heartbeat hb;
        hb.worker_id = w.id;
        hb.role = WorkerRole::kLearner;
        hb.host = "bench";
        hb.unix_s = unix_now();
        if (!w.lease_id.empty()) {
          const double held_s = std::chrono::duration<double>(now - w.granted_at).count();
          hb.leases.push_back({w.lease_id, w.job_id, static_cast<uint64_t>(held_s * 1000), 0.5f, 0});
        }
        outbox_.emplace_back(std::move(hb));
        ++heartbeats_sent_;
        timers_.push({now + ms(o_.heartbeat_s), t.worker, Kind::kHeartbeat, 0});
        return;
      }
    }
  }

  Status write(const LeaseRequest& r) { return lease_.requests.write(r); }
  Status write(const Heartbeat& h) { return lease_.heartbeats.write(h); }
  Status write(const JobResult& r) { return lease_.results.write(r); }

  void loop() {
    std::vector<Outgoing> out;
    std::unique_lock lock(mu_);
    while (!stopping_) {
      const auto now = Clock::now();
      while (!timers_.empty() && timers_.top().at <= now) {
        const Timer t = timers_.top();
        timers_.pop();
        fire(t, now);
      }
      if (!outbox_.empty()) {
        out.swap(outbox_);
        lock.unlock();  // writes may block (reliable topics): never under the lock the callbacks need
        for (const auto& m : out) {
          if (!std::visit([this](const auto& x) { return write(x); }, m).ok()) ++write_errors_;
        }
        out.clear();
        lock.lock();
        continue;
      }
      if (timers_.empty())
        cv_.wait(lock);
      else
        cv_.wait_until(lock, timers_.top().at);
    }
  }

  Bus& bus_;
  const Options o_;
  scheduler::LeaseEndpoints lease_;
  std::thread thread_;

  std::mutex mu_;
  std::condition_variable cv_;
  // Guarded by mu_:
  bool stopping_ = false;
  std::mt19937_64 rng_;  // seeded from (run seed, first worker index): a process replays its choices
  std::vector<VirtualWorker> workers_;
  std::priority_queue<Timer, std::vector<Timer>, std::greater<Timer>> timers_;
  std::vector<Outgoing> outbox_;
  std::vector<GrantRecord> records_;
  std::vector<size_t> record_of_;  // by worker: the record of its current lease
  uint64_t requests_sent_ = 0, heartbeats_sent_ = 0, results_sent_ = 0, releases_sent_ = 0, revoked_ = 0;
  uint64_t write_errors_ = 0;  // written by the timer thread only
};

// ---- the coordinator ------------------------------------------------------------------------------

// Durable commits/s of raw SQLite on the disk of `path`: WAL, synchronous=FULL, one small UPDATE per
// BEGIN IMMEDIATE..COMMIT, for `seconds`. What one grant costs when every grant commits alone.
Result<double> sqlite_commit_rate(const std::string& path, double seconds) {
  sqlite3* db = nullptr;
  if (sqlite3_open(path.c_str(), &db) != SQLITE_OK) {
    const std::string why = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return internal_error("baseline database " + path + ": " + why);
  }
  auto exec = [&](const char* sql) -> Status {
    char* err = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &err) == SQLITE_OK) return Status::success();
    const std::string why = err ? err : "unknown error";
    sqlite3_free(err);
    return internal_error("baseline database " + path + ": " + sql + ": " + why);
  };
  Status st = exec("PRAGMA journal_mode = WAL");
  if (st.ok()) st = exec("PRAGMA synchronous = FULL");
  if (st.ok()) st = exec("CREATE TABLE t (id INTEGER PRIMARY KEY, v INTEGER NOT NULL); INSERT INTO t VALUES (1, 0)");
  uint64_t commits = 0;
  const auto t0 = Clock::now();
  while (st.ok() && Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    st = exec("BEGIN IMMEDIATE; UPDATE t SET v = v + 1 WHERE id = 1; COMMIT");
    ++commits;
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  sqlite3_close(db);
  if (!st.ok()) return st;
  return static_cast<double>(commits) / dt;
}

// Songs that split into exactly `jobs` clips: 10-clip songs of 200 s (5,001 control steps at the
// default stretch 1.25) and one shorter song for the rest, one note a second, every song distinct.
std::vector<Song> synthetic_songs(uint32_t jobs) {
  std::vector<Song> songs;
  for (uint32_t k = 0; jobs > 0; ++k) {
    const uint32_t clips = std::min<uint32_t>(jobs, 10);
    jobs -= clips;
    // n clips of 550 steps need (550 (n - 1), 550 n] steps, steps = int(D * 1.25 * 20 + 1): D = 20 n.
    const int seconds = 20 * static_cast<int>(clips);
    Song s;
    s.title = "bench " + std::to_string(k);
    s.source = "bench:" + std::to_string(k);
    s.stretch = 1.25;
    for (int i = 0; i < seconds; ++i)
      s.notes.push_back({static_cast<uint8_t>(21 + (i * 7 + k * 13) % 88), static_cast<uint8_t>(40 + k % 80),
                         static_cast<double>(i), static_cast<double>(i + 1)});
    s.song_id = music::song_content_id(s);
    songs.push_back(std::move(s));
  }
  return songs;
}

uint64_t db_bytes(const std::string& db) {
  uint64_t total = 0;
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm"}) {
    const auto n = fs::file_size(db + suffix, ec);
    if (!ec) total += n;
  }
  return total;
}

double mib(uint64_t kb) { return static_cast<double>(kb) / 1024.0; }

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

double percentile(std::vector<int64_t>& v, double p) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return static_cast<double>(v[k]) / 1000.0;
}

// Parses the workers' output into records and adds their summaries to `r`.
void parse_worker_output(const std::string& text, std::vector<GrantRecord>& out, SizeReport& r) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string what;
    l >> what;
    if (what == "grant") {
      GrantRecord g;
      int kept = 0;
      l >> g.job_id >> g.lease_id >> g.worker >> g.latency_us >> g.granted_ns >> g.done_ns >> kept;
      g.kept = kept != 0;
      if (l) out.push_back(std::move(g));
    } else if (what == "summary") {
      std::string kv;
      while (l >> kv) {
        const auto eq = kv.find('=');
        if (eq == std::string::npos) continue;
        const uint64_t v = std::strtoull(kv.c_str() + eq + 1, nullptr, 10);
        const std::string k = kv.substr(0, eq);
        if (k == "requests") r.requests += v;
        if (k == "heartbeats") r.heartbeats += v;
        if (k == "results") r.results += v;
        if (k == "revoked") r.revoked += v;
        if (k == "write_errors") r.write_errors += v;
        if (k == "cpu_ms") r.workers_cpu_ms += v;
      }
    }
  }
}

struct Config {
  std::vector<uint32_t> sizes;
  uint32_t processes = 2, rounds = 3;
  double work_ms = 500, heartbeat_s = 2, request_every_s = 1, round_timeout_s = 300;
  uint64_t seed = 1;
};

class Coordinator {
 public:
  Coordinator(const Config& c, const BusOptions& bo, std::string dir, Bus& bus, ChildProcess& scheduler,
              scheduler::Store& store)
      : c_(c), bo_(bo), dir_(std::move(dir)), bus_(bus), scheduler_(scheduler), store_(store), rss_(scheduler.pid()) {}

  SizeReport run_size(uint32_t n) {
    SizeReport r;
    r.workers = n;
    r.processes = std::min(c_.processes, n);
    const size_t rss_from = rss_.size();
    r.rss_kb_start = process_rss_kb(scheduler_.pid());
    const double cpu0 = process_cpu_s(scheduler_.pid());
    const auto t0 = Clock::now();
    const std::string tag = "bench-sched-" + std::to_string(getpid()) + "-n" + std::to_string(n);
    std::vector<ChildProcess> procs;
    std::vector<std::string> ready;
    uint32_t first = 0;
    for (uint32_t p = 0; p < r.processes; ++p) {
      const uint32_t count = n / r.processes + (p < n % r.processes ? 1 : 0);
      ready.push_back(dir_ + "/ready-" + std::to_string(n) + "-" + std::to_string(p));
      std::vector<std::string> argv = {self_executable(),
                                       "bench",
                                       "scheduler-workers",
                                       "--tag",
                                       tag,
                                       "--first",
                                       std::to_string(first),
                                       "--count",
                                       std::to_string(count),
                                       "--work-ms",
                                       std::to_string(c_.work_ms),
                                       "--heartbeat-s",
                                       std::to_string(c_.heartbeat_s),
                                       "--request-every-s",
                                       std::to_string(c_.request_every_s),
                                       "--seed",
                                       std::to_string(c_.seed),
                                       "--ready-file",
                                       ready.back()};
      const auto dds = bus_flags(bo_);
      argv.insert(argv.end(), dds.begin(), dds.end());
      ChildProcess::Options po;
      po.capture_stdout = true;
      po.log_path = dir_ + "/workers.log";
      auto child = ChildProcess::spawn(argv, po);
      if (!child.ok()) {
        r.error = child.status().message();
        return r;
      }
      procs.push_back(std::move(child).value());
      first += count;
    }
    const bool up = wait_until(
        [&] { return std::all_of(ready.begin(), ready.end(), [](const std::string& f) { return fs::exists(f); }); },
        std::chrono::seconds(60));
    if (!up) r.error = "the worker processes did not match the scheduler within 60 s (see " + dir_ + "/workers.log)";
    // One request period with the fleet idle: every worker has asked once and gone on asking.
    if (up) std::this_thread::sleep_for(ms(c_.request_every_s + 0.5));
    for (uint32_t k = 0; up && k < c_.rounds && r.error.empty(); ++k) {
      auto round = run_round(n, k);
      if (!round.ok()) {
        r.error = round.status().message();
        break;
      }
      r.rounds.push_back(*round);
    }
    std::vector<GrantRecord> records;
    for (auto& p : procs) p.signal(SIGTERM);
    for (auto& p : procs) {
      parse_worker_output(p.read_stdout(), records, r);
      if (p.wait(std::chrono::seconds(30)).value_or(-1) != 0 && r.error.empty())
        r.error = "a worker process did not stop cleanly (see " + dir_ + "/workers.log)";
    }
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    r.scheduler_cores = (process_cpu_s(scheduler_.pid()) - cpu0) / r.seconds;
    r.workers_cores = static_cast<double>(r.workers_cpu_ms) / 1000.0 / r.seconds;
    const auto [peak, last] = rss_.peak_last(rss_from);
    r.rss_kb_peak = std::max(peak, r.rss_kb_start);
    r.rss_kb_end = last ? last : process_rss_kb(scheduler_.pid());
    analyse(records, r);
    if (records_csv_) {
      for (const GrantRecord& g : records)
        std::fprintf(records_csv_, "%u,%s,%s,%u,%lld,%lld,%lld,%d\n", n, g.job_id.c_str(), g.lease_id.c_str(), g.worker,
                     static_cast<long long>(g.latency_us), static_cast<long long>(g.granted_ns),
                     static_cast<long long>(g.done_ns), g.kept ? 1 : 0);
      for (const Round& d : r.rounds)
        std::fprintf(records_csv_, "%u,submitted,%s,,,%lld,,\n", n, d.queue_id.c_str(),
                     static_cast<long long>(d.submitted_ns));
    }
    return r;
  }

  // Every grant as a CSV line (fleet size, job, lease, worker, latency us, granted ns, done ns, kept).
  void write_records_to(FILE* f) { records_csv_ = f; }

 private:
  Result<Round> run_round(uint32_t n, uint32_t k) {
    QueueSubmission q;
    q.request_id = scheduler::random_request_id("bench-n" + std::to_string(n) + "-r" + std::to_string(k));
    q.client = "pianola bench scheduler";
    q.kind = JobKind::kSpecialist;
    q.target_f1 = 0.9f;
    q.step_budget = 1'000'000;
    q.songs = synthetic_songs(kJobsPerRound);
    const auto t_submit = Clock::now();
    auto reply = scheduler::submit_queue(bus_, q, 60);
    if (!reply.ok()) return reply.status();
    if (!reply->error.empty()) return internal_error("the scheduler refused the queue: " + reply->error);
    if (reply->jobs_created != kJobsPerRound)
      return internal_error("the queue has " + std::to_string(reply->jobs_created) + " jobs, not " +
                            std::to_string(kJobsPerRound) + " (synthetic songs out of step with the clip splitter)");
    Round round;
    round.queue_id = reply->queue_id;
    const auto t_reply = Clock::now();
    round.submit_ms = std::chrono::duration<double, std::milli>(t_reply - t_submit).count();
    round.submitted_ns = mono_ns(t_reply);
    // Done when the database says every job succeeded (durable, not just reported). Reading the
    // counts is one aggregate query; ten a second is noise next to the scheduler's work.
    const auto deadline = Clock::now() + ms(c_.round_timeout_s);
    for (;;) {
      auto counts = store_.queue_counts();
      if (!counts.ok()) return counts.status();
      uint32_t succeeded = 0, failed = 0;
      for (const auto& qc : *counts)
        if (qc.queue_id == round.queue_id) succeeded = qc.succeeded, failed = qc.failed + qc.cancelled;
      if (succeeded + failed == kJobsPerRound) break;
      if (Clock::now() > deadline)
        return timeout_error("round " + std::to_string(k + 1) + " at " + std::to_string(n) +
                             " workers: " + std::to_string(succeeded) + " of " + std::to_string(kJobsPerRound) +
                             " jobs succeeded after " + std::to_string(c_.round_timeout_s) + " s");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    round.rss_kb_end = process_rss_kb(scheduler_.pid());
    round.db_bytes_end = db_bytes(store_.path());
    return round;
  }

  void analyse(const std::vector<GrantRecord>& records, SizeReport& r) {
    std::map<std::string, std::vector<const GrantRecord*>> by_job;
    std::map<std::string, std::vector<int64_t>> kept_times;  // queue -> grant times of kept grants
    std::vector<int64_t> latencies;
    std::map<std::string, Round*> rounds;
    for (auto& round : r.rounds) rounds[round.queue_id] = &round;
    std::map<std::string, std::pair<int64_t, int64_t>> span;  // queue -> first grant, last result
    for (const GrantRecord& g : records) {
      const std::string queue = g.job_id.substr(0, g.job_id.rfind('-'));
      if (!rounds.count(queue)) continue;  // a job of another run of this database
      ++r.grants;
      by_job[g.job_id].push_back(&g);
      if (!g.kept) {
        ++r.extra_grants;
        continue;
      }
      kept_times[queue].push_back(g.granted_ns);
      if (g.latency_us >= 0)
        latencies.push_back(g.latency_us);
      else
        ++r.unknown_latency;
      auto& [lo, hi] = span.try_emplace(queue, g.granted_ns, g.done_ns).first->second;
      lo = std::min(lo, g.granted_ns);
      hi = std::max(hi, g.done_ns);
    }
    r.p50_ms = percentile(latencies, 0.50);
    r.p99_ms = percentile(latencies, 0.99);
    r.max_ms = latencies.empty() ? 0 : static_cast<double>(*std::max_element(latencies.begin(), latencies.end())) / 1e3;
    double rate_sum = 0;
    for (auto& [queue, times] : kept_times) {
      std::sort(times.begin(), times.end());
      const size_t lo = times.size() / 10, hi = times.size() * 9 / 10;
      Round& round = *rounds[queue];
      if (hi > lo && times[hi] > times[lo])
        round.grants_per_s = static_cast<double>(hi - lo) / (static_cast<double>(times[hi] - times[lo]) * 1e-9);
      round.seconds = static_cast<double>(span[queue].second - span[queue].first) * 1e-9;
      rate_sum += round.grants_per_s;
    }
    if (!r.rounds.empty()) r.grants_per_s = rate_sum / static_cast<double>(r.rounds.size());
    // Against the database: every job of these queues succeeded, leased exactly as often as the
    // workers saw grants, and held by one worker at a time.
    for (const auto& round : r.rounds) {
      auto jobs = store_.jobs(round.queue_id);
      if (!jobs.ok()) {
        r.error = jobs.status().message();
        return;
      }
      for (const auto& j : *jobs) {
        r.expired += j.expirations;
        if (j.state != scheduler::kSucceeded) ++r.lost;
        const auto it = by_job.find(j.job_id);
        const size_t seen = it == by_job.end() ? 0 : it->second.size();
        if (seen != j.leases) ++r.lease_mismatch;
        // Held by two workers at once: kept leases whose [granted, done] overlap (one after another,
        // after an expiry, is the protocol working; `expired` counts those).
        std::vector<std::pair<int64_t, int64_t>> held;
        if (it != by_job.end())
          for (const GrantRecord* g : it->second)
            if (g->kept)
              held.emplace_back(g->granted_ns, g->done_ns ? g->done_ns : std::numeric_limits<int64_t>::max());
        std::sort(held.begin(), held.end());
        for (size_t h = 1; h < held.size(); ++h)
          if (held[h].first < held[h - 1].second) {
            ++r.duplicated;
            break;
          }
      }
    }
  }

  const Config& c_;
  const BusOptions bo_;
  const std::string dir_;
  Bus& bus_;
  ChildProcess& scheduler_;
  scheduler::Store& store_;
  FILE* records_csv_ = nullptr;
  RssSampler rss_;
};

Result<std::vector<uint32_t>> parse_sizes(const std::string& text) {
  std::vector<uint32_t> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    uint32_t v = 0;
    auto [p, ec] = std::from_chars(item.data(), item.data() + item.size(), v);
    if (ec != std::errc() || p != item.data() + item.size() || v == 0 || v > 100000)
      return invalid_argument("--workers '" + text + "': expected fleet sizes 1..100000, comma-separated");
    out.push_back(v);
  }
  if (out.empty()) return invalid_argument("--workers needs at least one fleet size");
  return out;
}

bool domain_given(int argc, char** argv) {
  if (const char* v = std::getenv("PIANOLA_DOMAIN"); v && *v) return true;
  for (int i = 0; i < argc; ++i)
    if (std::string_view(argv[i]) == "--domain" || std::string_view(argv[i]).rfind("--domain=", 0) == 0) return true;
  return false;
}

// Grants/s the fleet asks for when every grant is instant: n workers, each taking work_ms on average.
double offered(const Config& c, uint32_t n) { return c.work_ms > 0 ? n / (c.work_ms / 1000.0) : 0; }

// Memory that stays flat: at each fleet size, the scheduler's RSS after its last round is within
// max(2 MiB, 10%) of that after its second; the first round warms up (SQLite's page cache, the
// table of a new fleet's workers). Rounds add jobs to the database, not to memory. With fewer than
// three rounds there is nothing to judge.
bool memory_flat(const SizeReport& r) {
  if (r.rounds.size() < 3) return true;
  const double warm = mib(r.rounds[1].rss_kb_end), last = mib(r.rounds.back().rss_kb_end);
  return last - warm <= std::max(2.0, 0.1 * warm);
}

bool nothing_lost(const SizeReport& r) {
  return r.error.empty() && r.lost == 0 && r.duplicated == 0 && r.lease_mismatch == 0;
}

// The baseline, measured before and after the fleet sizes (a shared disk's speed drifts during a
// run); ratios use the mean of the two.
struct Baseline {
  double before = 0, after = 0;
  double mean() const { return (before + after) / 2; }
};

void print_json(const Config& c, const Baseline& base, const std::vector<SizeReport>& reports, uint64_t db_final) {
  const double baseline = base.mean();
  std::string out = "{\"jobs_per_round\":" + std::to_string(kJobsPerRound) + ",\"rounds\":" + std::to_string(c.rounds) +
                    ",\"work_ms\":" + std::to_string(c.work_ms) + ",\"heartbeat_s\":" + std::to_string(c.heartbeat_s) +
                    ",\"request_every_s\":" + std::to_string(c.request_every_s) +
                    ",\"baseline_sqlite_commits_per_s\":" + std::to_string(baseline) +
                    ",\"baseline_before\":" + std::to_string(base.before) +
                    ",\"baseline_after\":" + std::to_string(base.after) + ",\"sizes\":[";
  for (size_t i = 0; i < reports.size(); ++i) {
    const SizeReport& r = reports[i];
    out += (i ? "," : "") + std::string("{\"workers\":") + std::to_string(r.workers) +
           ",\"processes\":" + std::to_string(r.processes) + ",\"grants_per_s\":" + std::to_string(r.grants_per_s) +
           ",\"offered_grants_per_s\":" +
           (offered(c, r.workers) > 0 ? std::to_string(offered(c, r.workers)) : std::string("null")) +
           ",\"grants_per_s_over_baseline\":" + std::to_string(baseline > 0 ? r.grants_per_s / baseline : 0) +
           ",\"p50_ms\":" + std::to_string(r.p50_ms) + ",\"p99_ms\":" + std::to_string(r.p99_ms) +
           ",\"max_ms\":" + std::to_string(r.max_ms) + ",\"grants\":" + std::to_string(r.grants) +
           ",\"extra_grants\":" + std::to_string(r.extra_grants) +
           ",\"unknown_latency\":" + std::to_string(r.unknown_latency) + ",\"requests\":" + std::to_string(r.requests) +
           ",\"heartbeats\":" + std::to_string(r.heartbeats) + ",\"results\":" + std::to_string(r.results) +
           ",\"revoked\":" + std::to_string(r.revoked) + ",\"write_errors\":" + std::to_string(r.write_errors) +
           ",\"rss_mib\":{\"start\":" + std::to_string(mib(r.rss_kb_start)) +
           ",\"peak\":" + std::to_string(mib(r.rss_kb_peak)) + ",\"end\":" + std::to_string(mib(r.rss_kb_end)) +
           "},\"lost\":" + std::to_string(r.lost) + ",\"duplicated\":" + std::to_string(r.duplicated) +
           ",\"lease_mismatch\":" + std::to_string(r.lease_mismatch) + ",\"expired\":" + std::to_string(r.expired) +
           ",\"memory_flat\":" + (memory_flat(r) ? "true" : "false") + ",\"seconds\":" + std::to_string(r.seconds) +
           ",\"scheduler_cores\":" + std::to_string(r.scheduler_cores) +
           ",\"workers_cores\":" + std::to_string(r.workers_cores) + ",\"rounds\":[";
    for (size_t k = 0; k < r.rounds.size(); ++k) {
      const Round& d = r.rounds[k];
      out += (k ? "," : "") + std::string("{\"queue_id\":") + json_quote(d.queue_id) +
             ",\"grants_per_s\":" + std::to_string(d.grants_per_s) + ",\"seconds\":" + std::to_string(d.seconds) +
             ",\"submit_ms\":" + std::to_string(d.submit_ms) + ",\"rss_mib_end\":" + std::to_string(mib(d.rss_kb_end)) +
             ",\"db_mib_end\":" + std::to_string(static_cast<double>(d.db_bytes_end) / 1048576.0) + "}";
    }
    out += "]" + (r.error.empty() ? std::string() : ",\"error\":" + json_quote(r.error)) + "}";
  }
  out += "],\"cores_online\":" + std::to_string(sysconf(_SC_NPROCESSORS_ONLN)) +
         ",\"db_mib_final\":" + std::to_string(static_cast<double>(db_final) / 1048576.0) +
         ",\"targets\":{\"at_workers\":1000,\"grants_per_s_min\":1000,\"p99_ms_max\":20,\"lost\":0,\"duplicated\":0}}";
  std::printf("%s\n", out.c_str());
}

void print_text(const Config& c, const Baseline& base, const std::vector<SizeReport>& reports, uint64_t db_final) {
  const double baseline = base.mean();
  std::printf(
      "scheduler scale: %u rounds of %u clips per fleet size; work %.0f ms mean, heartbeat %.1f s, "
      "re-ask %.1f s\n",
      c.rounds, kJobsPerRound, c.work_ms, c.heartbeat_s, c.request_every_s);
  std::printf(
      "baseline: raw SQLite %.0f durable commits/s (WAL, synchronous=FULL, same disk; %.0f before the fleets, %.0f "
      "after)\n\n",
      baseline, base.before, base.after);
  std::printf("%8s %5s %9s %9s %6s %7s %7s %7s %6s %22s %7s  %s\n", "WORKERS", "PROCS", "OFFERED/S", "GRANTS/S",
              "/BASE", "P50_MS", "P99_MS", "MAX_MS", "EXTRA", "RSS_MIB start/peak/end", "DB_MIB", "CHECKS");
  for (const SizeReport& r : reports) {
    const double db = r.rounds.empty() ? 0 : static_cast<double>(r.rounds.back().db_bytes_end) / 1048576.0;
    char checks[160];
    std::snprintf(checks, sizeof checks, "lost %llu, duplicated %llu, lease mismatch %llu, expired %llu",
                  static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(r.duplicated),
                  static_cast<unsigned long long>(r.lease_mismatch), static_cast<unsigned long long>(r.expired));
    char rss[64];
    std::snprintf(rss, sizeof rss, "%.1f/%.1f/%.1f", mib(r.rss_kb_start), mib(r.rss_kb_peak), mib(r.rss_kb_end));
    char offer[32] = "no limit";  // --work-ms 0: every worker asks again at once
    if (offered(c, r.workers) > 0) std::snprintf(offer, sizeof offer, "%.0f", offered(c, r.workers));
    std::printf("%8u %5u %9s %9.0f %6.2f %7.2f %7.2f %7.1f %6llu %22s %7.1f  %s\n", r.workers, r.processes, offer,
                r.grants_per_s, baseline > 0 ? r.grants_per_s / baseline : 0, r.p50_ms, r.p99_ms, r.max_ms,
                static_cast<unsigned long long>(r.extra_grants), rss, db, checks);
    for (size_t k = 0; k < r.rounds.size(); ++k)
      std::printf("%8s round %zu: %s submitted in %.0f ms, %.0f grants/s, %.2f s, RSS after %.1f MiB, DB %.1f MiB\n",
                  "", k + 1, r.rounds[k].queue_id.c_str(), r.rounds[k].submit_ms, r.rounds[k].grants_per_s,
                  r.rounds[k].seconds, mib(r.rounds[k].rss_kb_end),
                  static_cast<double>(r.rounds[k].db_bytes_end) / 1048576.0);
    std::printf("%8s requests %llu, heartbeats %llu, results %llu, revoked %llu, write errors %llu\n", "",
                static_cast<unsigned long long>(r.requests), static_cast<unsigned long long>(r.heartbeats),
                static_cast<unsigned long long>(r.results), static_cast<unsigned long long>(r.revoked),
                static_cast<unsigned long long>(r.write_errors));
    std::printf("%8s CPU over %.0f s: scheduler %.2f cores, worker processes %.2f cores (of %ld)\n", "", r.seconds,
                r.scheduler_cores, r.workers_cores, sysconf(_SC_NPROCESSORS_ONLN));
    if (!r.error.empty()) std::printf("%8s ERROR: %s\n", "", r.error.c_str());
  }
  std::printf("\ndatabase at the end: %.1f MiB\n", static_cast<double>(db_final) / 1048576.0);
  for (const SizeReport& r : reports) {
    if (r.workers != 1000) continue;
    std::printf("at 1,000 workers: %.0f grants/s (target >= 1,000: %s), p99 %.2f ms (target < 20: %s)\n",
                r.grants_per_s, r.grants_per_s >= 1000 ? "met" : "MISSED", r.p99_ms, r.p99_ms < 20 ? "met" : "MISSED");
  }
  const bool flat = std::all_of(reports.begin(), reports.end(), memory_flat);
  const bool kept = std::all_of(reports.begin(), reports.end(), nothing_lost);
  std::printf(
      "memory flat (RSS after the last round within max(2 MiB, 10%%) of that after the second, "
      "at each fleet size): %s\n",
      c.rounds < 3 ? "not judged (needs --rounds >= 3)"
      : flat       ? "met"
                   : "MISSED");
  std::printf("no job lost or duplicated: %s\n", kept ? "met" : "MISSED");
}

}  // namespace

int bench_scheduler_workers_main(int argc, char** argv) {
  ShutdownSignal shutdown;  // before any DDS thread starts
  auto args = Args::parse(argc, argv, 3, kWorkerFlags, true);
  if (!args.ok()) return fail("scheduler-workers", args.status());
  VirtualFleet::Options o;
  o.tag = args->get_or("tag", "");
  auto first = args->get_int("first", 0, 0, 1 << 30);
  auto count = args->get_int("count", 1, 1, 1 << 20);
  auto work = args->get_double("work-ms", o.work_ms);
  auto hb = args->get_double("heartbeat-s", o.heartbeat_s);
  auto every = args->get_double("request-every-s", o.request_every_s);
  auto seed = args->get_int("seed", 1, 0, (1LL << 62));
  for (const Status& st : {first.status(), count.status(), work.status(), hb.status(), every.status(), seed.status()})
    if (!st.ok()) return fail("scheduler-workers", st);
  if (o.tag.empty() || !(*work >= 0) || !(*hb > 0) || !(*every > 0))
    return fail("scheduler-workers", invalid_argument("needs --tag, --work-ms >= 0, --heartbeat-s and "
                                                      "--request-every-s > 0"));
  o.first = static_cast<uint32_t>(*first);
  o.count = static_cast<uint32_t>(*count);
  o.work_ms = *work;
  o.heartbeat_s = *hb;
  o.request_every_s = *every;
  o.seed = static_cast<uint64_t>(*seed);
  BusOptions bo = args->bus_options();
  bo.participant_name = "pianola-bench-workers";
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail("scheduler-workers", bus.status());
  {
    VirtualFleet fleet(**bus, o);
    if (Status st = fleet.start(std::chrono::seconds(30)); !st.ok()) return fail("scheduler-workers", st);
    if (auto ready = args->get("ready-file")) std::ofstream(*ready) << getpid() << "\n";
    while (!shutdown.wait_for(std::chrono::hours(1))) {
    }
    fleet.stop();
    fleet.print_records();
  }
  std::fflush(stdout);
  return 0;
}

int bench_scheduler_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, true);
  if (!args.ok()) return fail("scheduler", args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str());
    return 0;
  }
  Config c;
  auto sizes = parse_sizes(args->get_or("workers", "100,1000,10000"));
  auto procs = args->get_int("processes", 2, 1, 64);
  auto rounds = args->get_int("rounds", 3, 1, 1000);
  auto work = args->get_double("work-ms", c.work_ms);
  auto hb = args->get_double("heartbeat-s", c.heartbeat_s);
  auto every = args->get_double("request-every-s", c.request_every_s);
  auto timeout = args->get_double("round-timeout", c.round_timeout_s);
  auto seed = args->get_int("seed", 1, 0, (1LL << 62));
  auto batch = args->get_int("batch", 0, 0, 1 << 20);
  for (const Status& st : {sizes.status(), procs.status(), rounds.status(), work.status(), hb.status(), every.status(),
                           timeout.status(), seed.status(), batch.status()})
    if (!st.ok()) return fail("scheduler", st);
  if (!(*work >= 0 && *hb > 0 && *every > 0 && *timeout > 0))
    return fail("scheduler", invalid_argument("--work-ms must be >= 0, --heartbeat-s, --request-every-s and "
                                              "--round-timeout > 0"));
  c.sizes = *sizes;
  c.processes = static_cast<uint32_t>(*procs);
  c.rounds = static_cast<uint32_t>(*rounds);
  c.work_ms = *work;
  c.heartbeat_s = *hb;
  c.request_every_s = *every;
  c.round_timeout_s = *timeout;
  c.seed = static_cast<uint64_t>(*seed);
  const bool json = args->has("json");
  BusOptions bo = args->bus_options();
  if (!domain_given(argc, argv)) bo.domain = kDefaultDomain;

  std::string tmpl = (fs::temp_directory_path() / "pianola_bench_scheduler_XXXXXX").string();
  if (::mkdtemp(tmpl.data()) == nullptr)
    return fail("scheduler", internal_error("cannot create a directory under " + fs::temp_directory_path().string()));
  const std::string dir = tmpl;
  struct Cleanup {
    std::string dir;
    bool keep;
    ~Cleanup() {
      std::error_code ec;
      if (!keep) fs::remove_all(dir, ec);
    }
  } cleanup{dir, args->has("keep")};
  if (cleanup.keep) std::fprintf(stderr, "pianola bench scheduler: keeping %s\n", dir.c_str());

  Baseline base;
  auto before = sqlite_commit_rate(dir + "/baseline-before.db", 3.0);
  if (!before.ok()) return fail("scheduler", before.status());
  base.before = *before;

  const std::string db = dir + "/scheduler.db";
  std::vector<std::string> sargv = {self_executable(), "scheduler", "--db", db};
  if (*batch > 0) sargv.insert(sargv.end(), {"--batch", std::to_string(*batch)});
  const auto dds = bus_flags(bo);
  sargv.insert(sargv.end(), dds.begin(), dds.end());
  ChildProcess::Options so;
  so.log_path = dir + "/scheduler.log";  // a line per grant and per result: not this command's output
  auto sched = ChildProcess::spawn(sargv, so);
  if (!sched.ok()) return fail("scheduler", sched.status());

  BusOptions mine = bo;
  mine.participant_name = "pianola-bench-scheduler";
  auto bus = Bus::open(mine);
  if (!bus.ok()) return fail("scheduler", bus.status());
  // The scheduler has created its database once it answers; a status request is the handshake.
  ControlRequest hello;
  hello.request_id = scheduler::random_request_id("bench-hello");
  hello.client = "pianola bench scheduler";
  hello.verb = "status";
  if (auto r = scheduler::control_request(**bus, hello, 60); !r.ok()) return fail("scheduler", r.status());
  auto store = scheduler::Store::open(db);  // the benchmark's own connection: reads only
  if (!store.ok()) return fail("scheduler", store.status());

  std::vector<SizeReport> reports;
  {
    Coordinator coord(c, bo, dir, **bus, *sched, **store);
    std::unique_ptr<FILE, int (*)(FILE*)> csv(nullptr, &std::fclose);
    if (auto path = args->get("records")) {
      csv.reset(std::fopen(path->c_str(), "w"));
      if (!csv) return fail("scheduler", invalid_argument("--records: cannot write " + *path));
      coord.write_records_to(csv.get());
    }
    for (uint32_t n : c.sizes) {
      if (!json) std::fprintf(stderr, "pianola bench scheduler: %u virtual workers...\n", n);
      reports.push_back(coord.run_size(n));
    }
  }
  sched->signal(SIGTERM);
  const int code = sched->wait(std::chrono::seconds(30)).value_or(-1);
  const uint64_t db_final = db_bytes(db);
  auto after = sqlite_commit_rate(dir + "/baseline-after.db", 3.0);
  if (!after.ok()) return fail("scheduler", after.status());
  base.after = *after;
  if (json)
    print_json(c, base, reports, db_final);
  else
    print_text(c, base, reports, db_final);
  const bool ok = code == 0 && std::all_of(reports.begin(), reports.end(), nothing_lost);
  if (code != 0) std::fprintf(stderr, "pianola bench scheduler: the scheduler exited with %d\n", code);
  return ok ? 0 : 1;
}

}  // namespace pianola
