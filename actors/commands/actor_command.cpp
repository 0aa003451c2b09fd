// `pianola actor`: one stateless actor process for a job (thin main over actors/worker).
#include <cstdio>

#include "actors/commands/commands.h"
#include "actors/worker/actor.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola actor --job ID [--actor-id NAME] [--eval-every N | --eval-only] [--episodes N]\n"
    "                     [--job-wait S] [DDS flags]\n"
    "       pianola actor --scheduler [--actor-id NAME] [--eval-every N] [DDS flags]\n"
    "\n"
    "Plays the job's clip with the job's latest policy and publishes transitions, episode statistics\n"
    "and telemetry. The job (song, clip, seed, config) and the weights come over DDS; the actor keeps\n"
    "no state and can be killed and restarted at any time.\n"
    "\n"
    "With --scheduler the scheduler picks the job (the running specialist with the fewest actors) and\n"
    "moves the actor when jobs start and finish; every 5th episode evaluates unless --eval-every says.\n";

const std::vector<FlagSpec> kFlags = {
    {"job", true, "job id (as announced by its learner on pianola/jobs)"},
    {"scheduler", false, "let the scheduler choose the job, and follow its rebalancing"},
    {"actor-id", true, "unique name (default actor@host:pid); seeds this actor's random stream"},
    {"eval-every", true, "every Nth episode evaluates the policy's mean (default 0: never)"},
    {"eval-only", false, "every episode evaluates; no transitions"},
    {"episodes", true, "stop after N episodes (default: run until stopped)"},
    {"job-wait", true, "seconds to wait for the job's announcement (default 60)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("actor", st); }

int run(int argc, char** argv) {
  auto parsed = parse_command("actor", argc, argv, 2, kFlags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  if (args->has("scheduler") == args->has("job")) return fail(invalid_argument("give --job ID or --scheduler"));
  auto every = args->get_int("eval-every", args->has("scheduler") ? 5 : 0, 0, 1000000);
  auto episodes = args->get_int("episodes", 0, 0, 1LL << 40);
  auto wait = args->get_double("job-wait", 60);
  for (const Status& st : {every.status(), episodes.status(), wait.status()})
    if (!st.ok()) return fail(st);
  ShutdownSignal shutdown;
  if (args->has("scheduler")) {
    actor::LeasedActorOptions lo;
    lo.actor_id = args->get_or("actor-id", process_id("actor"));
    lo.eval_every = static_cast<int>(*every);
    if (args->has("job-wait")) lo.job_wait_s = *wait;
    BusOptions bo = args->bus_options();
    bo.participant_name = lo.actor_id;
    auto bus = Bus::open(bo);
    if (!bus.ok()) return fail(bus.status());
    if (Status st = actor::run_leased_actor(**bus, lo, shutdown); !st.ok()) return fail(st);
    return 0;
  }
  actor::ActorOptions o;
  o.job_id = *args->get("job");
  o.actor_id = args->get_or("actor-id", process_id("actor"));
  o.eval_every = static_cast<int>(*every);
  o.eval_only = args->has("eval-only");
  o.max_episodes = *episodes;
  o.job_wait_s = *wait;
  BusOptions bo = args->bus_options();
  bo.participant_name = o.actor_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  const Status st = actor::run_actor(**bus, o, shutdown);
  if (!st.ok()) return fail(st);
  return 0;
}

}  // namespace

Command actor_command() { return {"actor", "run a stateless actor for a job", &run}; }

}  // namespace pianola
