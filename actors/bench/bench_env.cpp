// `pianola bench env`: control steps/s of the piano env on one core, with raw MuJoCo stepping of
// the same model (10 x mj_step per control step, same actions) measured in the same run, and the
// share of step time that is not physics (goal window, observation, rewards, OT, metrics).
#include "actors/bench/bench_env.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <sched.h>
#include <vector>

#include "actors/env/task.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/music/builtin.h"

namespace pianola {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench env [--seconds S] [--song NAME] [--hand NAME] [--reward ot|none]\n"
    "                         [--policy random|smooth] [--no-hand-collisions] [--broadphase pianola|mujoco]\n"
    "                         [--actuation sparse|mujoco] [--json]\n"
    "\n"
    "Steps the piano env with seeded uniform random actions on one core and, alternating with it in\n"
    "rounds, the same model with raw MuJoCo (10 x mj_step per control step, the same controls, no\n"
    "task). Prints env and raw control steps/s, their ratio, and the env's own split between physics\n"
    "and task work, and per 100-step round the range of raw MuJoCo's rate and of env / raw (a machine\n"
    "whose speed moved during the run shows a wide raw range and a steady ratio). Targets: task work\n"
    "<= 3 % of physics, env >= 800 control steps/s.\n"
    "The env steps with pianola's contact broadphase and sparse actuation (actors/env/physics.h,\n"
    "broadphase.h, actuation.h; MuJoCo's results bit for bit) and gravity compensation as joint forces\n"
    "(gravcomp.h; equal to MuJoCo's to 1e-12); the raw loop is MuJoCo 2.2.2 as is, with the hands'\n"
    "weight held up through xfrc_applied.\n";

const std::vector<FlagSpec> kFlags = {
    {"seconds", true, "total measuring time (default 6)"},
    {"song", true, "built-in song (default twinkle)"},
    {"hand", true, "hand registry entry (default shadow_e3m5)"},
    {"reward", true, "reward variant (default ot)"},
    {"policy", true, "random (uniform actions, worst case) or smooth (low-pass random walk; default random)"},
    {"no-hand-collisions", false, "hands touch only the piano (RoboPianist's disable_hand_collisions)"},
    {"broadphase", true, "the env's contact broadphase: pianola (default) or mujoco (MuJoCo's own)"},
    {"actuation", true, "the env's transmission and actuation: sparse (default) or mujoco (MuJoCo's dense stages)"},
    {"json", false, "print one JSON object"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("bench env", st); }

}  // namespace

int bench_env_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, false);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return 0;
  }
  auto seconds = args->get_double("seconds", 6.0);
  if (!seconds.ok()) return fail(seconds.status());
  auto variant = env::parse_reward_variant(args->get_or("reward", "ot"));
  if (!variant.ok()) return fail(variant.status());
  const std::string song_name = args->get_or("song", "twinkle");
  auto song = music::find_builtin_song(song_name);
  if (!song) return fail(invalid_argument("no built-in song '" + song_name + "'"));
  auto traj = music::make_trajectory(*song);
  if (!traj.ok()) return fail(traj.status());
  auto trajectory = std::make_shared<const music::NoteTrajectory>(std::move(traj).value());

  env::SceneConfig sc;
  sc.hand = args->get_or("hand", sc.hand);
  sc.hand_collisions = !args->has("no-hand-collisions");
  auto broadphase = env::parse_broadphase(args->get_or("broadphase", "pianola"));
  if (!broadphase.ok()) return fail(broadphase.status().with_context("--broadphase"));
  sc.broadphase = *broadphase;
  const std::string actuation = args->get_or("actuation", "sparse");
  if (actuation != "sparse" && actuation != "mujoco")
    return fail(invalid_argument("--actuation must be sparse or mujoco"));
  sc.sparse_actuation = actuation == "sparse";
  const std::string policy = args->get_or("policy", "random");
  if (policy != "random" && policy != "smooth") return fail(invalid_argument("--policy must be random or smooth"));
  auto scene = env::build_scene(sc);
  if (!scene.ok()) return fail(scene.status());

  // One core: the figure is per core, and the two loops must not migrate differently.
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(sched_getcpu(), &set);
  sched_setaffinity(0, sizeof set, &set);

  env::TaskConfig tc;
  tc.fingering = *variant;
  env::PianoEnv penv(*scene, tc);
  const mjModel* m = (*scene)->m();
  env::DataPtr raw(mj_makeData(m));

  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const int na = penv.action_dim();
  // A fixed, seeded action sequence both loops replay: uniform in [-1, 1], or a random walk that
  // moves each action by at most 0.1 per step (closer to what a trained policy does).
  std::vector<float> actions(static_cast<size_t>(na) * 4096);
  for (size_t i = 0; i < actions.size(); ++i) {
    if (policy == "random" || i < static_cast<size_t>(na)) {
      actions[i] = policy == "random" ? u(rng) : 0.0f;
    } else {
      actions[i] = std::clamp(actions[i - static_cast<size_t>(na)] + 0.1f * u(rng), -1.0f, 1.0f);
    }
  }

  // The raw loop: same controls, plain mj_step, nothing else. Gravity compensation is applied in
  // both so the hands move alike.
  auto raw_reset = [&] {
    mj_resetData(m, raw.get());
    const auto& hands = (*scene)->hands;
    for (const auto& h : hands)
      for (int b : h.bodies) raw->xfrc_applied[6 * b + 2] = m->body_mass[b] * 9.81;
    mj_forward(m, raw.get());
  };
  int raw_t = 0;
  size_t raw_action = 0, env_action = 0;
  auto run_raw = [&](int steps) {
    for (int s = 0; s < steps; ++s) {
      const float* a = &actions[(raw_action++ % 4096) * static_cast<size_t>(na)];
      int i = 0;
      for (const auto& h : (*scene)->hands)
        for (int id : h.actuators) {
          const double lo = m->actuator_ctrlrange[2 * id], hi = m->actuator_ctrlrange[2 * id + 1];
          raw->ctrl[id] = lo + (a[i++] + 1.0) * 0.5 * (hi - lo);
        }
      for (int k = 0; k < tc.substeps; ++k) mj_step(m, raw.get());
      if (++raw_t == trajectory->num_steps()) raw_reset(), raw_t = 0;
    }
  };
  auto run_env = [&](int steps) {
    for (int s = 0; s < steps; ++s) {
      const float* a = &actions[(env_action++ % 4096) * static_cast<size_t>(na)];
      if (penv.step(std::span<const float>(a, static_cast<size_t>(na))).done()) penv.reset(trajectory);
    }
  };
  penv.reset(trajectory);
  raw_reset();
  run_env(50);
  run_raw(50);

  const auto profile0 = penv.profile();
  double env_s = 0, raw_s = 0;
  long env_steps = 0, raw_steps = 0;
  const int kBlock = 100;
  double raw_round_min = 1e300, raw_round_max = 0, ratio_round_min = 1e300, ratio_round_max = 0;
  const auto deadline = Clock::now() + std::chrono::duration<double>(*seconds);
  while (Clock::now() < deadline) {
    auto t0 = Clock::now();
    run_env(kBlock);
    auto t1 = Clock::now();
    run_raw(kBlock);
    auto t2 = Clock::now();
    const double de = std::chrono::duration<double>(t1 - t0).count(),
                 dr = std::chrono::duration<double>(t2 - t1).count();
    env_s += de;
    raw_s += dr;
    env_steps += kBlock;
    raw_steps += kBlock;
    // Per round, to show a machine whose speed moved during the run (the ratio should not).
    raw_round_min = std::min(raw_round_min, kBlock / dr), raw_round_max = std::max(raw_round_max, kBlock / dr);
    ratio_round_min = std::min(ratio_round_min, dr / de), ratio_round_max = std::max(ratio_round_max, dr / de);
  }
  const auto& p = penv.profile();
  const double physics_s = p.physics_s - profile0.physics_s, task_s = p.task_s - profile0.task_s;
  const double env_rate = static_cast<double>(env_steps) / env_s;
  const double raw_rate = static_cast<double>(raw_steps) / raw_s;
  const double task_share = task_s / physics_s;
  const double task_us = 1e6 * task_s / static_cast<double>(p.steps - profile0.steps);
  // Pairs handed to MuJoCo's near phase per physics step (pianola broadphase only).
  const env::ContactBroadphase* bp = penv.broadphase();
  const double candidates = bp && bp->stats().passes
                                ? static_cast<double>(bp->stats().candidates) / static_cast<double>(bp->stats().passes)
                                : 0;
  const std::string bp_name(env::broadphase_name(bp ? env::Broadphase::kPianola : env::Broadphase::kMujoco));
  const env::Physics& physics = penv.physics();
  const std::string actuation_ran = physics.actuation() ? "sparse" : "mujoco";
  if (args->has("json")) {
    std::printf(
        "{\"song\":\"%s\",\"hand\":\"%s\",\"reward\":\"%s\",\"policy\":\"%s\",\"hand_collisions\":%s,\"control_steps\":"
        "%ld,\"env_steps_per_s\":%.1f,"
        "\"raw_steps_per_s\":%.1f,\"env_over_raw\":%.4f,\"task_over_physics\":%.4f,\"task_us_per_step\":%.2f,"
        "\"broadphase\":\"%s\",\"candidate_pairs_per_physics_step\":%.2f,\"broadphase_fallbacks\":%llu,"
        "\"actuation\":\"%s\",\"raw_round_min\":%.1f,\"raw_round_max\":%.1f,\"env_over_raw_round_min\":%.4f,"
        "\"env_over_raw_round_max\":%.4f,"
        "\"targets\":{\"task_over_physics_max\":0.03,\"env_steps_per_s_min\":800}}\n",
        song_name.c_str(), sc.hand.c_str(), args->get_or("reward", "ot").c_str(), policy.c_str(),
        sc.hand_collisions ? "true" : "false", env_steps, env_rate, raw_rate, env_rate / raw_rate, task_share, task_us,
        bp_name.c_str(), candidates, static_cast<unsigned long long>(bp ? bp->stats().fallbacks : 0),
        actuation_ran.c_str(), raw_round_min, raw_round_max, ratio_round_min, ratio_round_max);
  } else {
    std::printf("song %s, hand %s%s, reward %s, %s policy, %ld control steps each, one core\n", song_name.c_str(),
                sc.hand.c_str(), sc.hand_collisions ? "" : " (no hand-hand collisions)",
                args->get_or("reward", "ot").c_str(), policy.c_str(), env_steps);
    std::printf("env:              %8.1f control steps/s (target >= 800)\n", env_rate);
    std::printf("raw MuJoCo:       %8.1f control steps/s (10 x mj_step, same controls)\n", raw_rate);
    std::printf("env / raw:        %8.3f\n", env_rate / raw_rate);
    std::printf("per %d-step round: raw %.1f-%.1f control steps/s, env / raw %.3f-%.3f\n", kBlock, raw_round_min,
                raw_round_max, ratio_round_min, ratio_round_max);
    std::printf("task / physics:   %8.4f  (%.1f us of task work per step; target <= 0.03)\n", task_share, task_us);
    if (bp) {
      std::printf("broadphase:       pianola, %.1f candidate pairs per physics step, %llu fallbacks to MuJoCo's\n",
                  candidates, static_cast<unsigned long long>(bp->stats().fallbacks));
    } else {
      std::printf("broadphase:       mujoco (MuJoCo 2.2.2's own)\n");
    }
    std::printf("actuation:        %s\n", physics.actuation_summary().c_str());
  }
  return 0;
}

}  // namespace pianola
