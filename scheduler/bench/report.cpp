#include "scheduler/bench/report.h"

#include <algorithm>
#include <cstdio>
#include <string>
#include <unistd.h>

#include "common/json.h"

namespace pianola::scheduler_bench {
namespace {

double mib(uint64_t kb) { return static_cast<double>(kb) / 1024.0; }

}  // namespace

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

}  // namespace pianola::scheduler_bench
