// `pianola bench join`: how long a fleet of N actor processes takes to be discovered and placed by
// the scheduler, and what `pianola monitor` costs while it watches them (issue 6's target: < 5 % of
// a core). Everything runs on this machine: a scheduler on a temporary database, one learner with a
// small network training one job, and N `pianola actor --scheduler` processes started at once.
//
// Join time of an actor: from the moment it was started until its first ActorTelemetry arrives
// (it discovered the scheduler, was granted the job, found the learner's JobSpec and weights and
// stepped for a second). Baseline in the same run: the time for one bare process on the same
// domain to see N writers of a topic (DDS discovery alone), so join/discovery says what pianola adds.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <signal.h>
#include <thread>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/bus_options.h"
#include "common/dds/topics.h"
#include "common/music/builtin.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "common/shutdown.h"
#include "deploy/fleet/bench/bench_fleet.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench join [--actors N] [--watch S] [--json] [DDS flags]\n"
    "\n"
    "Starts a scheduler, one learner (a small network) on one job and N actors at once, and reports\n"
    "how long the actors take to join (first telemetry; p50 / max), the time DDS discovery alone needs\n"
    "to see N writers (baseline), and the CPU `pianola monitor` uses while it watches the fleet for S\n"
    "seconds (target < 5 % of a core). Runs on DDS domain 78 unless --domain says otherwise.\n";

int fail(const Status& st) { return command_failure("bench join", st); }

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

int bench_join_main(int argc, char** argv) {
  const std::vector<FlagSpec> flags = {
      {"actors", true, "actor processes (default: 2 x cores)"},
      {"watch", true, "seconds the monitor watches (default 10)"},
      {"json", false, "print one JSON object"},
      {"help", false, "show this help"},
  };
  auto parsed = parse_command("bench join", argc, argv, 3, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  const long long cores = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  auto nactors = args->get_int("actors", 2 * cores, 1, 512);
  auto watch_s = args->get_double("watch", 10);
  for (const Status& st : {nactors.status(), watch_s.status()})
    if (!st.ok()) return fail(st);
  BusOptions bo = args->bus_options();
  if (!args->has("domain") && !std::getenv("PIANOLA_DOMAIN")) bo.domain = 78;
  const std::vector<std::string> dds = bus_flags(bo);
  const std::string exe = self_executable();
  char tmpl[] = "/tmp/pianola_bench_join_XXXXXX";
  if (!mkdtemp(tmpl)) return fail(unavailable("cannot create a temporary directory"));
  const fs::path dir = tmpl;
  auto spawn = [&](std::vector<std::string> a, const std::string& log) {
    a.insert(a.begin(), exe);
    a.insert(a.end(), dds.begin(), dds.end());
    ChildProcess::Options o;
    o.log_path = (dir / log).string();
    return ChildProcess::spawn(a, o);
  };
  std::vector<ChildProcess> children;
  auto cleanup = [&] {
    for (auto it = children.rbegin(); it != children.rend(); ++it) it->signal(SIGTERM);
    for (auto it = children.rbegin(); it != children.rend(); ++it)
      if (!it->wait(std::chrono::seconds(20))) it->signal(SIGKILL);
    children.clear();
    std::error_code ec;
    fs::remove_all(dir, ec);
  };

  BusOptions mine = bo;
  mine.participant_name = "bench-join";
  auto bus = Bus::open(mine);
  if (!bus.ok()) return fail(bus.status());

  // Baseline: N bare processes each writing one topic (`pianola topic`-free: a publisher of actor
  // telemetry that never writes), seen by this process's reader: DDS discovery alone.
  double discovery_s = -1;
  {
    auto sub = (*bus)->subscribe<ActorTelemetry>(topics::kActorTelemetry, [](const ActorTelemetry&) {});
    if (!sub.ok()) return fail(sub.status());
    const auto t0 = Clock::now();
    std::vector<ChildProcess> bare;
    for (long long i = 0; i < *nactors; ++i) {
      auto c = spawn({"bench", "join-peer"}, "peer.log");
      if (!c.ok()) return fail(c.status());
      bare.push_back(std::move(c).value());
    }
    if (wait_until([&] { return sub->matched_writers() >= *nactors; }, std::chrono::seconds(60)))
      discovery_s = seconds(Clock::now() - t0);
    else
      std::fprintf(stderr,
                   "pianola bench join: only %d of %lld bare participants discovered within 60 s (the embedded "
                   "loopback config probes 120 participant indices per host)\n",
                   sub->matched_writers(), *nactors);
    for (auto& b : bare) b.signal(SIGTERM);
    for (auto& b : bare)
      if (!b.wait(std::chrono::seconds(10))) b.signal(SIGKILL);
    wait_until([&] { return sub->matched_writers() == 0; }, std::chrono::seconds(20));
  }

  // The fleet: a scheduler, a learner on one job, then N actors at once.
  std::mutex mu;
  std::map<std::string, double> first_seen;  // actor -> seconds after the actors were started
  Clock::time_point actors_start{};
  auto tel = (*bus)->subscribe<ActorTelemetry>(topics::kActorTelemetry, [&](const ActorTelemetry& t) {
    std::lock_guard lock(mu);
    if (actors_start != Clock::time_point{} && !first_seen.count(t.actor_id))
      first_seen[t.actor_id] = seconds(Clock::now() - actors_start);
  });
  if (!tel.ok()) return fail(tel.status());
  for (auto&& [a, log] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"scheduler", "--db", (dir / "sched.db").string()}, "scheduler.log"},
           {{"learner", "--scheduler", "--out", (dir / "ckpt").string(), "--set",
             "droq.hidden=32,droq.layers=2,droq.batch_size=32,droq.warmup_steps=200"},
            "learner.log"}}) {
    auto c = spawn(a, log);
    if (!c.ok()) {
      cleanup();
      return fail(c.status());
    }
    children.push_back(std::move(c).value());
  }
  QueueSubmission sub;
  sub.request_id = scheduler::random_request_id("bench-join");
  sub.client = "bench-join";
  sub.step_budget = 1ull << 40;
  sub.songs = {*music::find_builtin_song("middle_c")};  // one long job on the one-note song
  auto reply = scheduler::submit_queue(**bus, sub, 60);
  if (!reply.ok() || !reply->error.empty()) {
    cleanup();
    return fail(reply.ok() ? unavailable("submission refused: " + reply->error) : reply.status());
  }
  {
    std::lock_guard lock(mu);
    actors_start = Clock::now();
  }
  for (long long i = 0; i < *nactors; ++i) {
    auto c = spawn({"actor", "--scheduler", "--actor-id", "bench-actor-" + std::to_string(i)}, "actors.log");
    if (!c.ok()) {
      cleanup();
      return fail(c.status());
    }
    children.push_back(std::move(c).value());
  }
  const bool joined = wait_until(
      [&] {
        std::lock_guard lock(mu);
        return static_cast<long long>(first_seen.size()) >= *nactors;
      },
      std::chrono::seconds(180));
  std::vector<double> joins;
  {
    std::lock_guard lock(mu);
    for (const auto& [id, t] : first_seen) joins.push_back(t);
  }
  std::sort(joins.begin(), joins.end());

  // The monitor, watching the running fleet.
  double monitor_cpu = -1, watched = 0;
  {
    ChildProcess::Options o;
    o.log_path = "/dev/null";
    std::vector<std::string> a = {exe, "monitor", "--interval", "1"};
    a.insert(a.end(), dds.begin(), dds.end());
    auto m = ChildProcess::spawn(a, o);
    if (m.ok()) {
      std::this_thread::sleep_for(std::chrono::seconds(2));  // start-up (discovery) is not watching
      const double c0 = process_cpu_s(m->pid());
      const auto t0 = Clock::now();
      std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<long long>(*watch_s * 1000)));
      watched = seconds(Clock::now() - t0);
      monitor_cpu = (process_cpu_s(m->pid()) - c0) / watched;
      m->signal(SIGTERM);
      (void)m->wait(std::chrono::seconds(10));
    }
  }
  cleanup();

  const double p50 = joins.empty() ? -1 : joins[joins.size() / 2];
  const bool met = joined && monitor_cpu >= 0 && monitor_cpu < 0.05;
  const double maxj = joins.empty() ? -1 : joins.back();
  if (args->has("json")) {
    std::printf(
        "{\"actors\":%lld,\"joined\":%zu,\"join_p50_s\":%.3f,\"join_max_s\":%.3f,\"discovery_baseline_s\":%.3f,"
        "\"join_over_discovery\":%.2f,\"monitor_core_fraction\":%.4f,\"monitor_watch_s\":%.1f,\"target_met\":%s}\n",
        *nactors, joins.size(), p50, maxj, discovery_s, discovery_s > 0 ? maxj / discovery_s : -1.0, monitor_cpu,
        watched, met ? "true" : "false");
  } else {
    std::printf("fleet of %lld actor processes (+ scheduler + learner) on domain %u, %lld cores\n", *nactors, bo.domain,
                cores);
    std::printf("  joined                 %zu of %lld%s\n", joins.size(), *nactors, joined ? "" : " (timed out)");
    std::printf("  join time p50 / max    %.2f s / %.2f s (start -> first telemetry)\n", p50, maxj);
    std::printf("  baseline: DDS discovery of %lld bare writers  %.2f s   (join max / baseline %.2f)\n", *nactors,
                discovery_s, discovery_s > 0 ? maxj / discovery_s : -1.0);
    std::printf("  monitor CPU            %.2f %% of a core over %.0f s (target < 5 %%: %s)\n", 100 * monitor_cpu,
                watched, met ? "met" : (joined ? "NOT met" : "not measured: the fleet did not join"));
  }
  return joined ? 0 : 1;
}

// The baseline's peer: one participant with one (silent) telemetry writer, until SIGTERM.
int bench_join_peer_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, {}, true);
  if (!args.ok()) return fail(args.status());
  ShutdownSignal shutdown;
  auto bus = Bus::open(args->bus_options());
  if (!bus.ok()) return fail(bus.status());
  auto pub = (*bus)->publisher<ActorTelemetry>(topics::kActorTelemetry);
  if (!pub.ok()) return fail(pub.status());
  while (!shutdown.wait_for(std::chrono::seconds(1))) {
  }
  return 0;
}

}  // namespace pianola
