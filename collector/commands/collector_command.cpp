// `pianola collector`: one stateless DAgger collector for a dagger job (thin main over collector/).
#include <cstdio>

#include "collector/collector.h"
#include "collector/commands/commands.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/process.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola collector --job ID [--collector-id NAME] [--eval-every N] [--episodes N] [--job-wait S]\n"
    "                         [DDS flags]\n"
    "       pianola collector --scheduler [--collector-id NAME] [--eval-every N] [--job-wait S] [DDS flags]\n"
    "\n"
    "Collects RP1M++ data for a dagger job by DAgger: pulls the job's expert (the specialist named by\n"
    "its dagger.expert_job) over DDS and checks it plays its clip above dagger.min_expert_f1; the expert\n"
    "acts until the student (the job's bc learner) has trained, then the student acts and every state\n"
    "it visits is labelled with the expert's action. The steps go to the student's learner and to the\n"
    "recorder (pianola dataset record DIR), which acknowledges what it wrote.\n"
    "\n"
    "With --scheduler it takes its jobs from `pianola scheduler` instead: the scheduler points it at a\n"
    "running dagger job (the one with the fewest collectors) and moves it when that job ends.\n";

const std::vector<FlagSpec> kFlags = {
    {"job", true, "dagger job id (as announced by its student's learner on pianola/jobs)"},
    {"scheduler", false, "take dagger jobs from the scheduler (instead of --job)"},
    {"collector-id", true, "unique name (default collector@host:pid); seeds this collector's random stream"},
    {"eval-every", true, "every Nth episode evaluates the student's mean action (default 5; 0: never)"},
    {"episodes", true, "stop after N episodes (default: run until stopped)"},
    {"job-wait", true, "seconds to wait for the job's announcement (default 60; per grant with --scheduler: 30)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("collector", st); }

int run_scheduled(const Args& args, int eval_every, double job_wait_s) {
  collector::LeasedCollectorOptions o;
  o.collector_id = args.get_or("collector-id", process_id("collector"));
  o.eval_every = eval_every;
  o.job_wait_s = job_wait_s;
  BusOptions bo = args.bus_options();
  bo.participant_name = o.collector_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal shutdown;
  const Status st = collector::run_leased_collector(**bus, o, shutdown);
  if (!st.ok()) return fail(st);
  return 0;
}

int run(int argc, char** argv) {
  auto parsed = parse_command("collector", argc, argv, 2, kFlags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  const bool scheduled = args->has("scheduler");
  if (scheduled && (args->has("job") || args->has("episodes")))
    return fail(invalid_argument("--job and --episodes do not go with --scheduler (the scheduler assigns the job)"));
  if (!scheduled && !args->has("job")) return fail(invalid_argument("--job ID (or --scheduler) is required"));
  auto every = args->get_int("eval-every", 5, 0, 1000000);
  auto episodes = args->get_int("episodes", 0, 0, 1LL << 40);
  auto wait = args->get_double("job-wait", scheduled ? 30 : 60);
  for (const Status& st : {every.status(), episodes.status(), wait.status()})
    if (!st.ok()) return fail(st);
  if (scheduled) return run_scheduled(*args, static_cast<int>(*every), *wait);
  collector::CollectorOptions o;
  o.job_id = *args->get("job");
  o.collector_id = args->get_or("collector-id", process_id("collector"));
  o.eval_every = static_cast<int>(*every);
  o.max_episodes = *episodes;
  o.job_wait_s = *wait;
  BusOptions bo = args->bus_options();
  bo.participant_name = o.collector_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal shutdown;
  const Status st = collector::run_collector(**bus, o, shutdown);
  if (!st.ok()) return fail(st);
  return 0;
}

}  // namespace

Command collector_command() { return {"collector", "collect DAgger data for a dagger job", &run}; }

}  // namespace pianola
