// `pianola agent`: the node-side supervisor of a cluster. Starts as many actors (and, optionally,
// learners) as the node should run, all taking their work from the scheduler, restarts the ones that
// die, and stops them all on SIGTERM (learners checkpoint and give their jobs back). Run it from
// systemd or as a Slurm task (deploy/systemd, deploy/slurm); it holds no state of its own.
#include <cstdio>
#include <filesystem>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus_options.h"
#include "common/process.h"
#include "common/shutdown.h"
#include "deploy/fleet/commands.h"
#include "deploy/fleet/config_checks.h"
#include "deploy/fleet/supervisor.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: pianola agent [--actors N] [--collectors N] [--learners N --out DIR] [--log-dir DIR]\n"
    "                     [--name NAME] [--eval-every N] [--set k=v,...] [DDS flags]\n"
    "\n"
    "Runs N `pianola actor --scheduler` (default: one per core, minus the learners), C `pianola\n"
    "collector --scheduler` (default 0) and M `pianola learner --scheduler --out DIR` processes on this\n"
    "node, restarting any that exits (with a back-off for one that keeps dying), until SIGTERM or\n"
    "Ctrl-C stops them all. Children log to --log-dir (default: this process's stderr).\n";

int fail(const Status& st) { return command_failure("agent", st); }

int run(int argc, char** argv) {
  const std::vector<FlagSpec> flags = {
      {"actors", true, "actor processes (default: cores - learners, at least 1; 0 for a learner-only node)"},
      {"collectors", true, "DAgger collector processes for dagger jobs (default 0)"},
      {"learners", true, "learner processes (default 0)"},
      {"out", true, "learners' checkpoint directory (required with --learners)"},
      {"log-dir", true, "one log file per child here (default: inherit stderr)"},
      {"name", true, "prefix of the children's worker ids (default: this host's name)"},
      {"eval-every", true, "actors: every Nth episode evaluates (default 5)"},
      {"set", true, "learners: settings k=v,... (droq.*, scene.*, task.*)"},
      {"config", true, "learners: a file of such settings"},
      {"help", false, "show this help"},
  };
  auto parsed = parse_command("agent", argc, argv, 2, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  const long long cores = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  auto nlearners = args->get_int("learners", 0, 0, 256);
  if (!nlearners.ok()) return fail(nlearners.status());
  auto nactors = args->get_int("actors", std::max(1LL, cores - *nlearners), 0, 4096);
  auto ncollectors = args->get_int("collectors", 0, 0, 4096);
  auto eval_every = args->get_int("eval-every", 5, 0, 1000000);
  for (const Status& st : {nactors.status(), ncollectors.status(), eval_every.status()})
    if (!st.ok()) return fail(st);
  if (*nactors + *ncollectors + *nlearners == 0)
    return fail(invalid_argument("nothing to run: --actors 0 and no --collectors or --learners"));
  // The learners' settings, checked before any child starts (each would refuse them, in a restart loop).
  if (*nlearners > 0)
    if (auto config = config_from_args(*args, job_config_checks()); !config.ok()) return fail(config.status());
  if (*nlearners > 0 && !args->has("out")) return fail(invalid_argument("--learners needs --out DIR"));
  const std::string log_dir = args->get_or("log-dir", "");
  if (!log_dir.empty()) {
    std::error_code ec;
    fs::create_directories(log_dir, ec);
    if (ec) return fail(unavailable("cannot create " + log_dir + ": " + ec.message()));
  }
  const std::string name = args->get_or("name", host_name());
  const std::vector<std::string> dds = bus_flags(args->bus_options());
  const std::string exe = self_executable();

  Supervisor fleet("pianola agent");
  auto add = [&](const std::string& child, std::vector<std::string> a) {
    a.insert(a.begin(), exe);
    a.insert(a.end(), dds.begin(), dds.end());
    fleet.add(child, std::move(a), log_dir.empty() ? "" : (fs::path(log_dir) / (child + ".log")).string(), 0);
  };
  for (long long i = 0; i < *nlearners; ++i) {
    std::vector<std::string> a = {"learner", "--scheduler", "--out", *args->get("out")};
    for (const char* pass : {"set", "config"})
      if (auto v = args->get(pass)) a.insert(a.end(), {std::string("--") + pass, *v});
    add("learner-" + std::to_string(i), a);
  }
  for (long long i = 0; i < *nactors; ++i)
    add("actor-" + std::to_string(i), {"actor", "--scheduler", "--actor-id", name + "/actor-" + std::to_string(i),
                                       "--eval-every", std::to_string(*eval_every)});
  for (long long i = 0; i < *ncollectors; ++i)
    add("collector-" + std::to_string(i),
        {"collector", "--scheduler", "--collector-id", name + "/collector-" + std::to_string(i), "--eval-every",
         std::to_string(*eval_every)});
  ShutdownSignal shutdown;
  if (Status st = fleet.start_all(); !st.ok()) return fail(st);
  std::fprintf(stderr, "pianola agent: %lld actor(s), %lld collector(s), %lld learner(s) on %s\n", *nactors,
               *ncollectors, *nlearners, name.c_str());
  while (!shutdown.wait_for(std::chrono::milliseconds(500))) fleet.poll();
  std::fprintf(stderr, "pianola agent: stopping %zu child(ren)\n", fleet.running());
  fleet.stop_all();
  std::fprintf(stderr, "pianola agent: stopped (%d restart(s))\n", fleet.restarts());
  return 0;
}

}  // namespace

Command agent_command() {
  return {"agent", "run and supervise this node's actors (and learners) for the scheduler", &run};
}

}  // namespace pianola
