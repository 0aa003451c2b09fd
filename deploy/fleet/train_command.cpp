// `pianola train`: one specialist end to end on this machine — a learner and N actors as separate,
// supervised processes on loopback DDS, without the scheduler — with a live progress line and a
// final report.
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <signal.h>
#include <thread>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/topics.h"
#include "common/process.h"
#include "common/shutdown.h"
#include "deploy/fleet/commands.h"
#include "deploy/fleet/config_checks.h"

namespace pianola {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola train (--song FILE | --builtin NAME) [--clip K] --out DIR [--actors N] [--steps S]\n"
    "                     [--updates U] [--target-f1 X] [--seed N] [--config FILE] [--set k=v,...] [--reward ot|none]\n"
    "                     [--eval-every N] [--progress-csv FILE] [DDS flags]\n"
    "\n"
    "Trains one specialist on one clip: starts `pianola learner` and N `pianola actor` processes on\n"
    "this machine (restarting actors that die) and a checkpoint store (`pianola ckpt serve DIR`),\n"
    "prints progress every 2 s, and a report when the\n"
    "learner finishes. Ctrl-C stops cleanly (the learner checkpoints first); running it again with the\n"
    "same --out resumes. Budgets: --updates (default 60000) and --steps (env steps, default no limit);\n"
    "it stops earlier at --target-f1 (default 0.9; 0: none). With --progress-csv it also appends one row per progress "
    "line to FILE:\n"
    "wall_s,env_steps,updates,updates_per_env_step,eval_f1,best_eval_f1,cpu_s,actors_held (cpu_s: the\n"
    "learner's and actors' CPU seconds so far, for learning per core-hour). Exit status 3: the\n"
    "budget was spent below --target-f1.\n";

int fail(const Status& st) { return command_failure("train", st); }

constexpr const char* kDefaultSteps = "1000000000000";
constexpr const char* kDefaultUpdates = "60000";
constexpr const char* kDefaultTargetF1 = "0.9";

struct Progress {
  std::mutex mu;
  LearnerTelemetry learner;
  bool have_learner = false;
  std::map<std::string, ActorTelemetry> actors;
  float last_return = 0, last_f1 = -1, last_eval_f1 = -1, best_eval_f1 = -1;
  uint64_t episodes = 0;
};

int run(int argc, char** argv) {
  const std::vector<FlagSpec> flags = job_flags({
      {"actors", true, "actor processes (default: cores - 1, at least 1)"},
      {"eval-every", true, "actor 0 evaluates every Nth episode (default 4)"},
      {"progress-csv", true, "append a CSV row per progress line to FILE (learning curves)"},
  });
  auto parsed = parse_command("train", argc, argv, 2, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  if (!args->has("out")) return fail(invalid_argument("--out DIR is required"));
  auto song = song_from_args(*args);
  if (!song.ok()) return fail(song.status());
  auto clip = args->get_int("clip", 0, 0, 100000);
  const long long cores = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  auto nactors = args->get_int("actors", std::max(1LL, cores - 1), 1, 1024);
  auto eval_every = args->get_int("eval-every", 4, 0, 1000000);
  for (const Status& st : {clip.status(), nactors.status(), eval_every.status()})
    if (!st.ok()) return fail(st);
  const std::string job = args->get_or("job", default_job_id(*song, static_cast<uint32_t>(*clip)));
  if (auto config = config_from_args(*args, job_config_checks()); !config.ok()) return fail(config.status());

  const BusOptions bo = args->bus_options();
  const std::vector<std::string> dds = bus_flags(bo);

  const std::string exe = self_executable();
  std::vector<std::string> learner_argv = {exe, "learner", "--job", job};
  for (const char* pass : {"song", "builtin", "stretch", "clip", "out", "steps", "updates", "target-f1", "seed",
                           "config", "set", "reward", "hand", "checkpoint-every"}) {
    if (auto v = args->get(pass)) learner_argv.insert(learner_argv.end(), {std::string("--") + pass, *v});
  }
  // train's own defaults: run until the specialist plays (eval F1 0.9) or 60k updates are spent
  // (about 30 minutes of one CPU core), whatever the env steps; see the README for what a default
  // run reaches on a 2-core machine.
  for (const auto& [flag, value] :
       {std::pair{"steps", kDefaultSteps}, {"updates", kDefaultUpdates}, {"target-f1", kDefaultTargetF1}})
    if (!args->has(flag)) learner_argv.insert(learner_argv.end(), {std::string("--") + flag, value});
  learner_argv.insert(learner_argv.end(), dds.begin(), dds.end());
  auto actor_argv = [&](int i) {
    std::vector<std::string> a = {exe, "actor", "--job", job, "--actor-id", job + "/actor-" + std::to_string(i)};
    if (i == 0 && *eval_every > 0) a.insert(a.end(), {"--eval-every", std::to_string(*eval_every)});
    a.insert(a.end(), dds.begin(), dds.end());
    return a;
  };

  ShutdownSignal shutdown;
  BusOptions mon = bo;
  mon.participant_name = "pianola-train";
  auto bus = Bus::open(mon);
  if (!bus.ok()) return fail(bus.status());
  Progress progress;
  SubscribeOptions<LearnerTelemetry> lo;
  lo.want = [&](const LearnerTelemetry& t) { return t.job_id == job; };
  auto lsub = (*bus)->subscribe<LearnerTelemetry>(
      topics::kLearnerTelemetry,
      [&](const LearnerTelemetry& t) {
        std::lock_guard lock(progress.mu);
        progress.learner = t;
        progress.have_learner = true;
      },
      lo);
  SubscribeOptions<ActorTelemetry> ao;
  ao.want = [&](const ActorTelemetry& t) { return t.job_id == job; };
  auto asub = (*bus)->subscribe<ActorTelemetry>(
      topics::kActorTelemetry,
      [&](const ActorTelemetry& t) {
        std::lock_guard lock(progress.mu);
        progress.actors[t.actor_id] = t;
      },
      ao);
  SubscribeOptions<EpisodeStats> eo;
  eo.want = [&](const EpisodeStats& e) { return e.job_id == job; };
  auto esub = (*bus)->subscribe<EpisodeStats>(
      topics::kEpisodes,
      [&](const EpisodeStats& e) {
        std::lock_guard lock(progress.mu);
        ++progress.episodes;
        if (e.mode == EpisodeMode::kEval) {
          progress.last_eval_f1 = e.f1;
          progress.best_eval_f1 = std::max(progress.best_eval_f1, e.f1);
        } else {
          progress.last_return = e.episode_return;
          progress.last_f1 = e.f1;
        }
      },
      eo);
  for (const Status& st : {lsub.status(), asub.status(), esub.status()})
    if (!st.ok()) return fail(st);

  ChildProcess::Options capture;
  capture.capture_stdout = true;
  auto learner = ChildProcess::spawn(learner_argv, capture);
  if (!learner.ok()) return fail(learner.status());
  std::string report;
  std::thread reader([&] { report = learner->read_stdout(); });
  std::vector<std::optional<ChildProcess>> actors(static_cast<size_t>(*nactors));
  int restarts = 0;
  auto start_actor = [&](size_t i) {
    auto a = ChildProcess::spawn(actor_argv(static_cast<int>(i)), ChildProcess::Options{});
    if (a.ok())
      actors[i] = std::move(a).value();
    else
      std::fprintf(stderr, "pianola train: actor %zu did not start: %s\n", i, a.status().message().c_str());
  };
  for (size_t i = 0; i < actors.size(); ++i) start_actor(i);
  // A checkpoint store, so this run's checkpoints stay pullable (`pianola ckpt pull`) while it runs
  // and between learner restarts.
  std::vector<std::string> serve_argv = {exe, "ckpt", "serve", *args->get("out")};
  serve_argv.insert(serve_argv.end(), dds.begin(), dds.end());
  auto store = ChildProcess::spawn(serve_argv, ChildProcess::Options{});
  if (!store.ok())
    std::fprintf(stderr, "pianola train: checkpoint store did not start: %s\n", store.status().message().c_str());
  std::fprintf(stderr, "pianola train: job %s, %lld actors, checkpoints in %s\n", job.c_str(), *nactors,
               args->get("out")->c_str());

  // Learning curves: a row per progress line, with the CPU seconds of every child so far (an actor
  // that exits leaves its last reading behind).
  std::FILE* csv = nullptr;
  if (auto path = args->get("progress-csv")) {
    csv = std::fopen(path->c_str(), "a");
    if (!csv) return fail(unavailable("cannot open --progress-csv " + *path + " for appending"));
    if (std::ftell(csv) == 0)
      std::fprintf(csv, "wall_s,env_steps,updates,updates_per_env_step,eval_f1,best_eval_f1,cpu_s,actors_held\n");
  }
  std::map<pid_t, double> child_cpu;  // latest reading per child pid
  const auto t_start = Clock::now();
  std::optional<int> learner_rc;
  auto last_print = Clock::now();
  bool stopping = false;
  while (!learner_rc) {
    learner_rc = learner->wait(std::chrono::milliseconds(200));
    if (learner_rc) break;
    if (shutdown.requested() && !stopping) {
      stopping = true;
      std::fprintf(stderr, "pianola train: stopping (the learner writes a checkpoint first)\n");
      learner->signal(SIGTERM);
    }
    for (size_t i = 0; i < actors.size(); ++i) {
      if (!actors[i] || stopping) continue;
      if (auto rc = actors[i]->wait(std::chrono::milliseconds(0))) {
        std::fprintf(stderr, "pianola train: actor %zu exited with %d; restarting it\n", i, *rc);
        actors[i].reset();
        ++restarts;
        start_actor(i);
      }
    }
    if (Clock::now() - last_print >= std::chrono::seconds(2)) {
      last_print = Clock::now();
      std::lock_guard lock(progress.mu);
      double steps_per_s = 0, inference_ms = 0, held = 0;
      for (const auto& [id, t] : progress.actors)
        steps_per_s += t.steps_per_s, inference_ms += t.inference_ms, held += t.credit_wait_fraction;
      if (!progress.actors.empty()) {
        inference_ms /= static_cast<double>(progress.actors.size());
        held /= static_cast<double>(progress.actors.size());
      }
      const auto& l = progress.learner;
      if (csv) {
        auto read_cpu = [&](pid_t pid) { child_cpu[pid] = std::max(child_cpu[pid], process_cpu_s(pid)); };
        read_cpu(learner->pid());
        for (auto& a : actors)
          if (a) read_cpu(a->pid());
        double cpu = 0;
        for (const auto& [pid, c] : child_cpu) cpu += c;
        std::fprintf(csv, "%.1f,%llu,%llu,%.4f,%.4f,%.4f,%.1f,%.3f\n",
                     std::chrono::duration<double>(Clock::now() - t_start).count(),
                     static_cast<unsigned long long>(l.env_steps), static_cast<unsigned long long>(l.learner_steps),
                     l.updates_per_insert, std::max(0.0f, progress.last_eval_f1), std::max(0.0f, progress.best_eval_f1),
                     cpu, held);
        std::fflush(csv);
      }
      std::fprintf(stderr,
                   "steps %llu, updates %llu (%.0f/s, idle %.0f%%), %.3f updates/step (target %.3f, %s), replay %llu, "
                   "%zu actors %.0f steps/s (held %.0f%%, inference %.3f ms), return %.1f, F1 %.3f, eval F1 %.3f, "
                   "lag %.1f, dropped %llu\n",
                   static_cast<unsigned long long>(l.env_steps), static_cast<unsigned long long>(l.learner_steps),
                   l.updates_per_s, 100.0 * l.idle_fraction, l.updates_per_insert, l.target_updates_per_insert,
                   l.held ? "held" : "unthrottled", static_cast<unsigned long long>(l.replay_size),
                   progress.actors.size(), steps_per_s, 100.0 * held, inference_ms, progress.last_return,
                   progress.last_f1, progress.last_eval_f1, l.policy_lag,
                   static_cast<unsigned long long>(l.dropped_samples));
    }
  }
  for (auto& a : actors)
    if (a) a->signal(SIGTERM);
  if (store.ok()) store->signal(SIGTERM);
  for (auto& a : actors)
    if (a && !a->wait(std::chrono::seconds(10))) a->signal(SIGKILL);
  if (store.ok() && !store->wait(std::chrono::seconds(10))) store->signal(SIGKILL);
  reader.join();
  if (csv) std::fclose(csv);
  std::printf("%s", report.c_str());
  std::fprintf(stderr, "pianola train: learner exited with %d; %d actor restarts\n", *learner_rc, restarts);
  if (*learner_rc == 3) std::fprintf(stderr, "pianola train: the budget is spent below the target F1\n");
  return *learner_rc == 0 ? 0 : *learner_rc == 3 ? 3 : 1;
}

}  // namespace

Command train_command() { return {"train", "train one specialist on this machine (learner + actors)", &run}; }

}  // namespace pianola
