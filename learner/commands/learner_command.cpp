// `pianola learner`: one specialist learner process (in the pianola-learner binary, the only one that
// links libtorch).
#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "actors/env/config.h"
#include "actors/env/task.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dagger_config.h"
#include "common/json.h"
#include "common/log.h"
#include "learner/bc_config.h"
#include "learner/droq_config.h"
#include "learner/leased.h"
#include "learner/registry.h"
#include "learner/service.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola learner (--song FILE | --builtin NAME) [--clip K] --out DIR [--steps S] [--job ID]\n"
    "                       [--target-f1 X] [--seed N] [--config FILE] [--set k=v,...] [--reward ot|none]\n"
    "                       [--checkpoint-every S] [--publish-every N] [--max-policy-lag N] [--no-replay-file]\n"
    "                       [--expert-job ID] [DDS flags]\n"
    "\n"
    "       pianola learner --scheduler --out DIR [--kinds specialist,dagger] [--jobs N] [--config FILE]\n"
    "                       [--set k=v,...] [--no-replay-file] [DDS flags]\n"
    "\n"
    "Trains one specialist on one clip from the transitions `pianola actor --job ID` processes\n"
    "publish, with DroQ unless --set learner.algorithm=NAME names another learning algorithm.\n"
    "Announces the job on pianola/jobs, publishes weights on pianola/weights, checkpoints to\n"
    "DIR/<job>/v<version>.pnl (and over DDS) and its replay buffer to DIR/<job>/replay.bin (1.5 KB a\n"
    "transition; not with --no-replay-file). Restarted with the same --out it resumes from the newest\n"
    "valid checkpoint and its replay file. Prints a JSON report on stdout when done.\n"
    "\n"
    "With --expert-job ID the job is a dagger job instead: a student (learner.algorithm = bc unless\n"
    "--set says) learns by behaviour cloning from what `pianola collector --job JOB` processes collect\n"
    "with the specialist ID as expert (its newest checkpoint over DDS); it succeeds when a student\n"
    "episode's return reaches dagger.target_return_fraction of the expert's and a recorder\n"
    "(`pianola dataset record DIR`) has every trajectory on disk. The job id defaults to ID.dagger.\n"
    "\n"
    "With --scheduler it takes jobs from `pianola scheduler` instead, one after another (song, clip,\n"
    "seed, budget and target come with each lease; a resumed job's checkpoint is pulled over DDS when\n"
    "DIR lacks it), printing one JSON report line per finished job. Ctrl-C checkpoints and gives the\n"
    "job back to the scheduler. It takes specialist and dagger jobs unless --kinds says: a dagger job's\n"
    "lease names its expert and brings learner.algorithm = bc and its queue's dagger.* keys, which win\n"
    "over --set.\n";

void print_report(const std::string& job, const learner::LearnerReport& r, bool stopped) {
  std::printf(
      "{\"job\":%s,\"outcome\":\"%s\",\"target_f1\":%.4f,\"step_budget\":%llu,\"update_budget\":%llu,"
      "\"env_steps\":%llu,\"updates\":%llu,"
      "\"updates_per_env_step\":%.4f,\"target_updates_per_env_step\":%.4f,\"collection\":\"%s\",\"weights_version\":%"
      "llu,\"checkpoint\":%s,"
      "\"checkpoint_version\":%llu,\"resumed\":%s,\"replay_restored\":%lld,\"dropped\":%llu,\"last_eval_f1\":%.4f,"
      "\"best_eval_f1\":%.4f,"
      "\"last_return\":%.3f,\"idle_fraction\":%.3f,\"reached_target\":%s,\"stopped_by_signal\":%s}\n",
      json_quote(job).c_str(), learner::run_outcome(r), r.target_f1, static_cast<unsigned long long>(r.step_budget),
      static_cast<unsigned long long>(r.update_budget), static_cast<unsigned long long>(r.env_steps),
      static_cast<unsigned long long>(r.updates), r.updates_per_insert, r.target_updates_per_insert,
      r.collection.c_str(), static_cast<unsigned long long>(r.version), json_quote(r.checkpoint_path).c_str(),
      static_cast<unsigned long long>(r.checkpoint_version), r.resumed ? "true" : "false",
      static_cast<long long>(r.replay_restored), static_cast<unsigned long long>(r.dropped), r.last_eval_f1,
      r.best_eval_f1, r.last_return, r.idle_fraction, r.reached_target ? "true" : "false", stopped ? "true" : "false");
  if (r.dagger)  // one more line: the collection's account
    std::printf(
        "{\"job\":%s,\"dagger\":{\"trajectories\":%llu,\"expert_trajectories\":%llu,\"recorded\":%llu,"
        "\"unrecorded\":%llu,\"expert_f1\":%.4f,\"expert_return\":%.3f,\"target_return\":%.3f,"
        "\"best_student_return\":%.3f,\"best_student_f1\":%.4f,\"best_student_eval_f1\":%.4f,\"target_eval_f1\":%.4f}}"
        "\n",
        json_quote(job).c_str(), static_cast<unsigned long long>(r.trajectories),
        static_cast<unsigned long long>(r.expert_trajectories), static_cast<unsigned long long>(r.recorded),
        static_cast<unsigned long long>(r.unrecorded), r.expert_f1, r.expert_return, r.target_return,
        r.best_student_return, r.best_student_f1, r.best_student_eval_f1, r.target_f1_dagger);
  std::fflush(stdout);
}

int fail(const Status& st) { return command_failure("learner", st); }

// The whole effective config is checked before anything starts: the env's keys too (the actors
// use them, but a typo should stop the job here, not on every actor), DroQ's, the BC student's, and
// the learning algorithm's name.
std::vector<ConfigCheck> job_config_checks() {
  return {[](const auto& kv) { return env::EnvSettings::from_key_values(kv).status(); },
          [](const auto& kv) { return learner::DroqConfig::from_key_values(kv).status(); },
          [](const auto& kv) { return DaggerConfig::from_key_values(kv).status(); },
          [](const auto& kv) { return learner::BcConfig::from_key_values(kv).status(); },
          [](const auto& kv) { return learner::algorithm_for(kv).status(); }};
}

// The transition sizes the config's hand gives (from the hand registry; no model is compiled).
Result<env::TransitionDims> job_dims(const std::map<std::string, std::string>& config) {
  auto settings = env::EnvSettings::from_key_values(config);
  if (!settings.ok()) return settings.status();
  return env::transition_dims(settings->scene);
}

// --kinds: a comma-separated list of specialist and dagger (default both).
Result<std::vector<JobKind>> kinds_from_args(const Args& args) {
  std::vector<JobKind> out;
  std::stringstream ss(args.get_or("kinds", "specialist,dagger"));
  for (std::string k; std::getline(ss, k, ',');) {
    JobKind kind;
    if (k == "specialist")
      kind = JobKind::kSpecialist;
    else if (k == "dagger")
      kind = JobKind::kDagger;
    else
      return invalid_argument("--kinds: '" + k + "' is not a kind a learner runs (give specialist, dagger or both)");
    if (std::find(out.begin(), out.end(), kind) == out.end()) out.push_back(kind);
  }
  if (out.empty()) return invalid_argument("--kinds is empty (give specialist, dagger or both)");
  return out;
}

// --scheduler: jobs come from the scheduler; the flags give what every job shares.
int run_scheduled(const Args& args) {
  for (const char* per_job : {"song", "builtin", "clip", "job", "steps", "updates", "target-f1", "seed"})
    if (args.has(per_job))
      return fail(invalid_argument(std::string("--") + per_job +
                                   " comes with each lease under --scheduler (give it to `pianola submit`)"));
  auto config = config_from_args(args, job_config_checks());
  if (!config.ok()) return fail(config.status());
  auto publish = args.get_int("publish-every", 50, 1, 1000000);
  auto lag = args.get_int("max-policy-lag", 50, 1, 1000000);
  auto ckpt = args.get_double("checkpoint-every", 30);
  auto jobs = args.get_int("jobs", 0, 0, 1LL << 40);
  auto kinds = kinds_from_args(args);
  for (const Status& st : {publish.status(), lag.status(), ckpt.status(), jobs.status(), kinds.status()})
    if (!st.ok()) return fail(st);
  learner::LeasedLearnerOptions o;
  o.kinds = std::move(kinds).value();
  o.learner_id = process_id("learner");
  o.checkpoint_dir = *args.get("out");
  o.config = std::move(config).value();
  auto dims = job_dims(o.config);
  if (!dims.ok()) return fail(dims.status());
  o.state_dim = dims->state;
  o.action_dim = dims->action;
  o.checkpoint_every_s = *ckpt;
  o.publish_every_updates = static_cast<int>(*publish);
  o.max_policy_lag = static_cast<uint32_t>(*lag);
  o.max_jobs = *jobs;
  o.save_replay = !args.has("no-replay-file");
  o.on_job_done = [](const std::string& job, const learner::LearnerReport& r) { print_report(job, r, false); };
  ShutdownSignal shutdown;
  BusOptions bo = args.bus_options();
  bo.participant_name = o.learner_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  if (Status st = learner::run_leased_learner(**bus, o, shutdown); !st.ok()) return fail(st);
  return 0;
}

}  // namespace

int learner_command_main(int argc, char** argv) {
  const std::vector<FlagSpec> flags = job_flags({
      {"publish-every", true, "updates between weight publications (default 50)"},
      {"max-policy-lag", true, "drop transitions from weights older than this many versions (default 50)"},
      {"scheduler", false, "take jobs from the scheduler (song, clip, budget come with each lease)"},
      {"jobs", true, "with --scheduler: exit after N finished jobs (default 0: until stopped)"},
      {"kinds", true, "with --scheduler: the job kinds it takes, specialist,dagger (default both)"},
      {"no-replay-file", false, "do not save the replay buffer beside checkpoints nor restore it on resume"},
      {"expert-job", true, "a dagger job: train a student from collectors, with the specialist ID as expert"},
  });
  auto parsed = parse_command("learner", argc, argv, 2, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  if (!args->has("out")) return fail(invalid_argument("--out DIR is required"));
  if (args->has("scheduler")) return run_scheduled(*args);
  if (args->has("kinds")) return fail(invalid_argument("--kinds goes with --scheduler"));
  auto song = song_from_args(*args);
  if (!song.ok()) return fail(song.status());
  auto config = config_from_args(*args, job_config_checks());
  if (!config.ok()) return fail(config.status());
  auto clip = args->get_int("clip", 0, 0, 100000);
  auto steps = args->get_int("steps", 100000, 1, 1LL << 50);
  auto updates = args->get_int("updates", 0, 0, 1LL << 50);
  auto seed = args->get_int("seed", 1, 0, 1LL << 62);
  auto publish = args->get_int("publish-every", 50, 1, 1000000);
  auto lag = args->get_int("max-policy-lag", 50, 1, 1000000);
  auto ckpt = args->get_double("checkpoint-every", 30);
  auto target = args->get_double("target-f1", 0);
  for (const Status& st : {clip.status(), steps.status(), updates.status(), seed.status(), publish.status(),
                           lag.status(), ckpt.status(), target.status()})
    if (!st.ok()) return fail(st);

  learner::LearnerOptions o;
  o.song = std::move(song).value();
  o.clip_index = static_cast<uint32_t>(*clip);
  o.job_id = args->get_or("job", default_job_id(o.song, o.clip_index));
  if (args->has("expert-job")) {
    o.kind = JobKind::kDagger;
    o.job_id = args->get_or("job", *args->get("expert-job") + ".dagger");
    (*config)["dagger.expert_job"] = *args->get("expert-job");
    config->try_emplace("learner.algorithm", "bc");
    // The env's effective settings travel with the job, so that its dataset records them all.
    auto env = env::EnvSettings::from_key_values(*config);
    if (!env.ok()) return fail(env.status());
    for (const auto& [k, v] : env->to_key_values()) config->try_emplace(k, v);
  }
  o.learner_id = process_id("learner");
  o.seed = static_cast<uint64_t>(*seed);
  o.checkpoint_dir = *args->get("out");
  o.step_budget = static_cast<uint64_t>(*steps);
  o.update_budget = static_cast<uint64_t>(*updates);
  o.target_f1 = *target;
  o.checkpoint_every_s = *ckpt;
  o.publish_every_updates = static_cast<int>(*publish);
  o.max_policy_lag = static_cast<uint32_t>(*lag);
  o.save_replay = !args->has("no-replay-file");
  o.config = std::move(config).value();
  auto dims = job_dims(o.config);
  if (!dims.ok()) return fail(dims.status());
  o.state_dim = dims->state;
  o.action_dim = dims->action;

  ShutdownSignal shutdown;
  BusOptions bo = args->bus_options();
  bo.participant_name = o.learner_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  auto report = learner::run_learner(**bus, o, shutdown);
  if (!report.ok()) return fail(report.status());
  print_report(o.job_id, *report, shutdown.requested());
  // Below its target is a finished run that did not succeed: exit status 3 (the report says so).
  return std::string(learner::run_outcome(*report)) == "below_target" ? 3 : 0;
}

}  // namespace pianola
