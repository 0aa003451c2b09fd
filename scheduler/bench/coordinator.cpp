#include "scheduler/bench/coordinator.h"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>
#include <signal.h>
#include <unistd.h>

#include "common/music/builtin.h"
#include "common/music/trajectory.h"
#include "common/scheduling/client.h"

namespace pianola::scheduler_bench {
namespace {

namespace fs = std::filesystem;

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

double percentile(std::vector<int64_t>& v, double p) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return static_cast<double>(v[k]) / 1000.0;
}

}  // namespace

uint64_t db_bytes(const std::string& db) {
  uint64_t total = 0;
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm"}) {
    const auto n = fs::file_size(db + suffix, ec);
    if (!ec) total += n;
  }
  return total;
}

SizeReport Coordinator::run_size(uint32_t n) {
  SizeReport r;
  r.workers = n;
  r.processes = std::min(c_.processes, n);
  const size_t rss_from = rss_.size();
  r.rss_kb_start = process_rss_kb(scheduler_.pid());
  const double cpu0 = process_cpu_s(scheduler_.pid());
  const auto t0 = Clock::now();
  std::vector<ChildProcess> procs;
  std::vector<std::string> ready;
  if (Status st = spawn_workers(n, r.processes, procs, ready); !st.ok()) {
    r.error = st.message();
    return r;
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
  std::vector<GrantRecord> records = stop_workers(procs, r);
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  r.scheduler_cores = (process_cpu_s(scheduler_.pid()) - cpu0) / r.seconds;
  r.workers_cores = static_cast<double>(r.workers_cpu_ms) / 1000.0 / r.seconds;
  const auto [peak, last] = rss_.peak_last(rss_from);
  r.rss_kb_peak = std::max(peak, r.rss_kb_start);
  r.rss_kb_end = last ? last : process_rss_kb(scheduler_.pid());
  analyse(records, r);
  if (records_csv_) write_csv(n, records, r);
  return r;
}

Status Coordinator::spawn_workers(uint32_t n, uint32_t processes, std::vector<ChildProcess>& procs,
                                  std::vector<std::string>& ready) {
  const std::string tag = "bench-sched-" + std::to_string(getpid()) + "-n" + std::to_string(n);
  uint32_t first = 0;
  for (uint32_t p = 0; p < processes; ++p) {
    const uint32_t count = n / processes + (p < n % processes ? 1 : 0);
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
    if (!child.ok()) return child.status();
    procs.push_back(std::move(child).value());
    first += count;
  }
  return Status::success();
}

std::vector<GrantRecord> Coordinator::stop_workers(std::vector<ChildProcess>& procs, SizeReport& r) {
  std::vector<GrantRecord> records;
  FleetCounts counts;
  for (auto& p : procs) p.signal(SIGTERM);
  for (auto& p : procs) {
    parse_fleet_output(p.read_stdout(), records, counts);
    if (p.wait(std::chrono::seconds(30)).value_or(-1) != 0 && r.error.empty())
      r.error = "a worker process did not stop cleanly (see " + dir_ + "/workers.log)";
  }
  r.requests = counts.requests;
  r.heartbeats = counts.heartbeats;
  r.results = counts.results;
  r.revoked = counts.revoked;
  r.write_errors = counts.write_errors;
  r.workers_cpu_ms = counts.cpu_ms;
  return records;
}

void Coordinator::write_csv(uint32_t n, const std::vector<GrantRecord>& records, const SizeReport& r) {
  for (const GrantRecord& g : records)
    std::fprintf(records_csv_, "%u,%s,%s,%u,%lld,%lld,%lld,%d\n", n, g.job_id.c_str(), g.lease_id.c_str(), g.worker,
                 static_cast<long long>(g.latency_us), static_cast<long long>(g.granted_ns),
                 static_cast<long long>(g.done_ns), g.kept ? 1 : 0);
  for (const Round& d : r.rounds)
    std::fprintf(records_csv_, "%u,submitted,%s,,,%lld,,\n", n, d.queue_id.c_str(),
                 static_cast<long long>(d.submitted_ns));
}

Result<Round> Coordinator::run_round(uint32_t n, uint32_t k) {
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

void Coordinator::analyse(const std::vector<GrantRecord>& records, SizeReport& r) {
  GrantsByJob by_job;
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
  check_against_store(by_job, r);
}

void Coordinator::check_against_store(const GrantsByJob& by_job, SizeReport& r) {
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
          if (g->kept) held.emplace_back(g->granted_ns, g->done_ns ? g->done_ns : std::numeric_limits<int64_t>::max());
      std::sort(held.begin(), held.end());
      for (size_t h = 1; h < held.size(); ++h)
        if (held[h].first < held[h - 1].second) {
          ++r.duplicated;
          break;
        }
    }
  }
}

}  // namespace pianola::scheduler_bench
