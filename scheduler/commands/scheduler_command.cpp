// `pianola scheduler --db PATH [--lease S]`: the scheduler daemon (scheduler/daemon.h), until
// SIGINT/SIGTERM.
#include <cstdio>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/shutdown.h"
#include "scheduler/commands/commands.h"
#include "scheduler/daemon.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola scheduler --db PATH [--lease S] [--expire-every S] [--batch N]\n"
    "\n"
    "Serves song queues, job status and leases from the SQLite database PATH (created if absent)\n"
    "until SIGINT/SIGTERM. Every accepted submission is committed before it is answered, every lease\n"
    "before it is granted; requests that arrive together share one commit (--batch).\n";

const std::vector<FlagSpec> kFlags = {
    {"db", true, "SQLite database file (required)"},
    {"lease", true, "lease timeout in seconds (default 30)"},
    {"expire-every", true, "seconds between expiry sweeps (default 1)"},
    {"batch", true, "most requests committed in one transaction (default 256; 1: each alone)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("scheduler", st); }

int run(int argc, char** argv) {
  ShutdownSignal shutdown;  // before any DDS thread starts
  auto parsed = parse_command("scheduler", argc, argv, 2, kFlags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  scheduler::SchedulerOptions o;
  o.db_path = args->get_or("db", "");
  if (o.db_path.empty()) return fail(invalid_argument("--db PATH is required"));
  auto lease = args->get_double("lease", o.lease_s);
  auto every = args->get_double("expire-every", o.expire_every_s);
  auto batch = args->get_int("batch", o.max_batch, 1, 1 << 20);
  if (!batch.ok()) return fail(batch.status());
  o.max_batch = static_cast<uint32_t>(*batch);
  if (!lease.ok()) return fail(lease.status());
  if (!every.ok()) return fail(every.status());
  if (!(*lease > 0 && *lease < 1e6)) return fail(invalid_argument("--lease must be a number of seconds > 0"));
  if (!(*every > 0 && *every < 1e6)) return fail(invalid_argument("--expire-every must be a number of seconds > 0"));
  o.lease_s = *lease;
  o.expire_every_s = *every;
  o.scheduler_id = process_id("scheduler");
  BusOptions bo = args->bus_options();
  bo.participant_name = "pianola-scheduler";
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  const Status st = scheduler::run_scheduler(**bus, o, shutdown);
  if (!st.ok()) return fail(st);
  return 0;
}

}  // namespace

Command scheduler_command() { return {"scheduler", "serve song queues and job leases from an SQLite database", &run}; }

}  // namespace pianola
