// `pianola bench fleet`: end to end on this machine — one learner and N actors as separate processes
// on loopback DDS at the reference sizes. Reports env steps/s (fleet and per actor), the learner's
// updates/s and idle fraction (time it waited for data), the actors' policy inference time, and, as
// the baseline measured in the same run, one core stepping the same env alone.
#include "deploy/fleet/bench/bench_fleet.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <signal.h>
#include <thread>
#include <unistd.h>

#include "actors/env/task.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/topics.h"
#include "common/music/builtin.h"
#include "common/process.h"

namespace pianola {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench fleet [--actors N] [--seconds S] [--set k=v,...] [--json] [--domain N]\n"
    "\n"
    "Starts one learner and N actors (default: cores - 1) on the built-in song twinkle with the\n"
    "reference DroQ sizes, waits for the warm-up to end, then measures for S seconds (default 20).\n"
    "Baseline: the same env stepped alone on one core in this run. Reports the achieved update-to-data\n"
    "ratio against the configured one (droq.updates_per_step; held by the learner's credit unless\n"
    "learner.collection=unthrottled) and the share of time actors were held back. Targets: achieved\n"
    "ratio within 10 % of the configured one, learner idle <= 5 %, actor inference <= 0.2 ms per step.\n";

int fail(const Status& st) { return command_failure("bench fleet", st); }

// Control steps/s of one env alone, random actions, `seconds` long.
double single_env_rate(double seconds) {
  auto song = music::find_builtin_song("twinkle");
  auto traj = music::make_trajectory(*song);
  auto scene = env::build_scene(env::SceneConfig{});
  if (!traj.ok() || !scene.ok()) return 0;
  auto t = std::make_shared<const music::NoteTrajectory>(std::move(traj).value());
  env::PianoEnv e(*scene, env::TaskConfig{});
  e.reset(t);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> a(static_cast<size_t>(e.action_dim()));
  long steps = 0;
  const auto start = Clock::now();
  while (Clock::now() - start < std::chrono::duration<double>(seconds)) {
    for (auto& x : a) x = u(rng);
    if (e.step(a).done()) e.reset(t);
    ++steps;
  }
  return static_cast<double>(steps) / std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

int bench_fleet_main(int argc, char** argv) {
  const std::vector<FlagSpec> flags = {
      {"actors", true, "actor processes (default: cores - 1, at least 1)"},
      {"seconds", true, "measuring time after the warm-up (default 20)"},
      {"set", true, "learner config overrides, e.g. droq.batch_size=128"},
      {"json", false, "print one JSON object"},
      {"help", false, "show this help"},
  };
  auto parsed = parse_command("bench fleet", argc, argv, 3, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  const long long cores = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  auto nactors = args->get_int("actors", std::max(1LL, cores - 1), 1, 256);
  auto seconds = args->get_double("seconds", 20);
  if (!nactors.ok()) return fail(nactors.status());
  if (!seconds.ok()) return fail(seconds.status());

  const double baseline = single_env_rate(3.0);

  const BusOptions bo = args->bus_options();
  const std::vector<std::string> dds = bus_flags(bo);
  const std::string job = "bench-fleet-" + std::to_string(getpid());
  const auto dir = std::filesystem::temp_directory_path() / job;
  std::vector<std::string> largv = {
      self_executable(), "learner",       "--builtin",          "twinkle", "--job", job, "--out", dir.string(),
      "--steps",         "1000000000000", "--checkpoint-every", "1000000"};
  if (auto s = args->get("set")) largv.insert(largv.end(), {"--set", *s});
  largv.insert(largv.end(), dds.begin(), dds.end());

  BusOptions mon = bo;
  mon.participant_name = "pianola-bench-fleet";
  auto bus = Bus::open(mon);
  if (!bus.ok()) return fail(bus.status());
  std::mutex mu;
  std::vector<LearnerTelemetry> learner;
  std::map<std::string, ActorTelemetry> actors;
  bool measuring = false;
  double held_sum = 0;
  size_t held_n = 0;
  SubscribeOptions<LearnerTelemetry> lo;
  lo.want = [&](const LearnerTelemetry& t) { return t.job_id == job; };
  auto lsub = (*bus)->subscribe<LearnerTelemetry>(
      topics::kLearnerTelemetry,
      [&](const LearnerTelemetry& t) {
        std::lock_guard lock(mu);
        learner.push_back(t);
      },
      lo);
  SubscribeOptions<ActorTelemetry> ao;
  ao.want = [&](const ActorTelemetry& t) { return t.job_id == job; };
  auto asub = (*bus)->subscribe<ActorTelemetry>(
      topics::kActorTelemetry,
      [&](const ActorTelemetry& t) {
        std::lock_guard lock(mu);
        actors[t.actor_id] = t;
        if (measuring) held_sum += t.credit_wait_fraction, ++held_n;
      },
      ao);
  if (!lsub.ok()) return fail(lsub.status());
  if (!asub.ok()) return fail(asub.status());

  ChildProcess::Options quiet;
  quiet.capture_stdout = true;  // the learner's JSON report is not this benchmark's output
  auto l = ChildProcess::spawn(largv, quiet);
  if (!l.ok()) return fail(l.status());
  std::vector<ChildProcess> as;
  for (long long i = 0; i < *nactors; ++i) {
    std::vector<std::string> a = {
        self_executable(), "actor", "--job", job, "--actor-id", job + "/" + std::to_string(i)};
    a.insert(a.end(), dds.begin(), dds.end());
    auto c = ChildProcess::spawn(a, ChildProcess::Options{});
    if (!c.ok()) return fail(c.status());
    as.push_back(std::move(c).value());
  }
  // Warm-up: until the learner has trained for a few seconds.
  const bool trained = wait_until(
      [&] {
        std::lock_guard lock(mu);
        return !learner.empty() && learner.back().learner_steps > 0;
      },
      std::chrono::seconds(300));
  std::this_thread::sleep_for(std::chrono::seconds(3));
  size_t first = 0;
  uint64_t env0 = 0, upd0 = 0;
  {
    std::lock_guard lock(mu);
    first = learner.size();
    if (!learner.empty()) env0 = learner.back().env_steps, upd0 = learner.back().learner_steps;
    measuring = true;
  }
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(*seconds));
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  double idle = 0, lag = 0, inference = 0, actor_rate = 0;
  uint64_t env1 = 0, upd1 = 0, dropped = 0;
  size_t n = 0;
  double target = 0, held = 0;
  bool held_mode = false;
  {
    std::lock_guard lock(mu);
    measuring = false;
    held = held_n ? held_sum / static_cast<double>(held_n) : 0.0;
    if (!learner.empty()) target = learner.back().target_updates_per_insert, held_mode = learner.back().held;
    for (size_t i = first; i < learner.size(); ++i, ++n) idle += learner[i].idle_fraction, lag += learner[i].policy_lag;
    if (!learner.empty())
      env1 = learner.back().env_steps, upd1 = learner.back().learner_steps, dropped = learner.back().dropped_samples;
    for (const auto& [id, t] : actors) inference += t.inference_ms, actor_rate += t.steps_per_s;
    if (!actors.empty()) inference /= static_cast<double>(actors.size());
  }
  l->signal(SIGTERM);
  for (auto& a : as) a.signal(SIGTERM);
  (void)l->read_stdout();
  (void)l->wait(std::chrono::seconds(30));
  for (auto& a : as) (void)a.wait(std::chrono::seconds(10));
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  if (!trained || n == 0) return fail(timeout_error("the learner never started training"));
  idle /= static_cast<double>(n);
  lag /= static_cast<double>(n);
  const double env_rate = static_cast<double>(env1 - env0) / dt, upd_rate = static_cast<double>(upd1 - upd0) / dt;
  const double per_actor = env_rate / static_cast<double>(*nactors);
  const double achieved = env_rate > 0 ? upd_rate / env_rate : 0.0;
  if (args->has("json")) {
    std::printf(
        "{\"actors\":%lld,\"seconds\":%.1f,\"env_steps_per_s\":%.1f,\"env_steps_per_s_per_actor\":%.1f,"
        "\"single_env_steps_per_s\":%.1f,\"per_actor_over_single\":%.3f,\"updates_per_s\":%.2f,"
        "\"updates_per_env_step\":%.4f,\"target_updates_per_env_step\":%.4f,\"collection\":\"%s\","
        "\"achieved_over_target\":%.3f,\"actors_held_fraction\":%.4f,\"learner_idle_fraction\":%.4f,"
        "\"policy_lag\":%.2f,\"inference_ms\":%.4f,\"dropped\":%llu,\"targets\":{\"achieved_over_target\":[0.9,1.1],"
        "\"learner_idle_fraction_max\":0.05,\"inference_ms_max\":0.2}}\n",
        *nactors, dt, env_rate, per_actor, baseline, per_actor / baseline, upd_rate, achieved, target,
        held_mode ? "held" : "unthrottled", target > 0 ? achieved / target : 0.0, held, idle, lag, inference,
        static_cast<unsigned long long>(dropped));
  } else {
    std::printf("one learner + %lld actors, %.0f s after warm-up, reference sizes\n", *nactors, dt);
    std::printf("env steps/s:        %8.1f fleet, %.1f per actor (actors report %.1f)\n", env_rate, per_actor,
                actor_rate);
    std::printf("single env (1 core):%8.1f  -> per actor / single: %.3f\n", baseline, per_actor / baseline);
    std::printf("learner:            %8.2f updates/s, idle %.1f%% (target <= 5%%)\n", upd_rate, 100 * idle);
    std::printf(
        "ratio:              %8.4f updates per env step, configured %.4f (%s): achieved/configured %.3f "
        "(target 0.9-1.1)\n",
        achieved, target, held_mode ? "held" : "unthrottled", target > 0 ? achieved / target : 0.0);
    std::printf("actors held back:   %8.1f%% of their time (waiting for the learner's credit)\n", 100 * held);
    std::printf("actors' inference:  %8.4f ms per step (target <= 0.2)\n", inference);
    std::printf("policy lag:         %8.2f versions; dropped %llu\n", lag, static_cast<unsigned long long>(dropped));
  }
  return 0;
}

}  // namespace pianola
