// `pianola bench scheduler`: the scheduler daemon at fleet scale. The real `pianola scheduler` runs
// as a child process on a temporary database; for each fleet size, a few worker processes (hidden verb
// `bench scheduler-workers`) each play many virtual learners over one DDS participant, speaking the
// lease protocol with LeaseClient's own pieces (virtual_fleet.h): ask, hold the lease for a short
// random work time while heartbeating, report success, ask again. Every fleet size works through
// fresh queues of 2,089 clips. Reported: lease grants/s, grant latency (request written -> grant
// received), the scheduler's RSS over time and the database size; checked afterwards against the
// database and the workers' own records: no job lost, none granted twice.
//
// The pieces: virtual_fleet.{h,cpp} (the virtual workers), coordinator.{h,cpp} (fleet sizes, rounds,
// checks), baseline.{h,cpp} (raw SQLite) and report.{h,cpp} (table, JSON); this file holds the flags
// and the two verbs.
//
// Baseline, measured in the same run on the same disk: raw SQLite durable commits/s (WAL,
// synchronous=FULL, one small UPDATE per BEGIN IMMEDIATE..COMMIT), i.e. what a grant costs when
// every grant commits alone; measured before and after the fleets (a shared disk drifts), grants/s
// is printed as a ratio of the mean.
#include "scheduler/bench/bench_scheduler.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <signal.h>
#include <sstream>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/dds/bus.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "common/shutdown.h"
#include "scheduler/bench/baseline.h"
#include "scheduler/bench/coordinator.h"
#include "scheduler/bench/report.h"
#include "scheduler/bench/virtual_fleet.h"
#include "scheduler/store.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using scheduler_bench::Baseline;
using scheduler_bench::Config;
using scheduler_bench::Coordinator;
using scheduler_bench::SizeReport;
using scheduler_bench::VirtualFleet;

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

// The flags of `bench scheduler` into `c`, and the scheduler's --batch (0: its own).
Status parse_config(const Args& args, Config& c, long long& batch_out) {
  auto sizes = parse_sizes(args.get_or("workers", "100,1000,10000"));
  auto procs = args.get_int("processes", 2, 1, 64);
  auto rounds = args.get_int("rounds", 3, 1, 1000);
  auto work = args.get_double("work-ms", c.work_ms);
  auto hb = args.get_double("heartbeat-s", c.heartbeat_s);
  auto every = args.get_double("request-every-s", c.request_every_s);
  auto timeout = args.get_double("round-timeout", c.round_timeout_s);
  auto seed = args.get_int("seed", 1, 0, (1LL << 62));
  auto batch = args.get_int("batch", 0, 0, 1 << 20);
  for (const Status& st : {sizes.status(), procs.status(), rounds.status(), work.status(), hb.status(), every.status(),
                           timeout.status(), seed.status(), batch.status()})
    if (!st.ok()) return st;
  if (!(*work >= 0 && *hb > 0 && *every > 0 && *timeout > 0))
    return invalid_argument("--work-ms must be >= 0, --heartbeat-s, --request-every-s and --round-timeout > 0");
  c.sizes = *sizes;
  c.processes = static_cast<uint32_t>(*procs);
  c.rounds = static_cast<uint32_t>(*rounds);
  c.work_ms = *work;
  c.heartbeat_s = *hb;
  c.request_every_s = *every;
  c.round_timeout_s = *timeout;
  c.seed = static_cast<uint64_t>(*seed);
  batch_out = *batch;
  return Status::success();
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
  long long batch = 0;
  if (Status st = parse_config(*args, c, batch); !st.ok()) return fail("scheduler", st);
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
  auto before = scheduler_bench::sqlite_commit_rate(dir + "/baseline-before.db", 3.0);
  if (!before.ok()) return fail("scheduler", before.status());
  base.before = *before;

  const std::string db = dir + "/scheduler.db";
  std::vector<std::string> sargv = {self_executable(), "scheduler", "--db", db};
  if (batch > 0) sargv.insert(sargv.end(), {"--batch", std::to_string(batch)});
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
  const uint64_t db_final = scheduler_bench::db_bytes(db);
  auto after = scheduler_bench::sqlite_commit_rate(dir + "/baseline-after.db", 3.0);
  if (!after.ok()) return fail("scheduler", after.status());
  base.after = *after;
  if (json)
    scheduler_bench::print_json(c, base, reports, db_final);
  else
    scheduler_bench::print_text(c, base, reports, db_final);
  const bool ok = code == 0 && std::all_of(reports.begin(), reports.end(), scheduler_bench::nothing_lost);
  if (code != 0) std::fprintf(stderr, "pianola bench scheduler: the scheduler exited with %d\n", code);
  return ok ? 0 : 1;
}

}  // namespace pianola
