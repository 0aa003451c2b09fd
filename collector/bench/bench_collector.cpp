// pianola bench collector (collector/bench/bench_collector.h). Both loops play whole episodes of one
// clip through actors/rollout with a sampled student policy (the Eigen network of the reference
// size, seeded random weights) on one core and publish what they make on the real topics of a
// loopback bus with no reader: the plain actor a Transition per step in 32-step TransitionBatches
// (as actors/worker/actor.cpp does), the collector everything collector/dagger_sink.cpp does per
// step (the expert's mean action on the same observation, the step's F1, the LabelledSteps chunk)
// and per episode (the trajectory kept for the recorder). The ratio is the collector's cost.
#include "collector/bench/bench_collector.h"

#include <chrono>
#include <cstdio>
#include <random>
#include <sched.h>

#include "actors/env/config.h"
#include "actors/env/scene.h"
#include "actors/rollout/rollout.h"
#include "collector/dagger_sink.h"
#include "common/cli/args.h"
#include "common/dds/topics.h"
#include "common/music/builtin.h"
#include "common/policy/policy.h"
#include "common/policy/registry.h"

namespace pianola {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench collector [--builtin NAME] [--seconds S] [--json] [DDS flags]\n"
    "\n"
    "A DAgger collector's env steps/s against a plain actor's on the same clip, same student network\n"
    "(reference size, seeded random weights), one core, alternating rounds, both publishing on a\n"
    "loopback bus with no reader. Target: collector / actor >= 0.9.\n";

const std::vector<FlagSpec> kFlags = {
    {"builtin", true, "built-in song whose clip 0 both play (default c_major_scale_right)"},
    {"seconds", true, "total measuring time, split into alternating rounds (default 12)"},
    {"json", false, "print one JSON object"},
    {"help", false, "show this help"}};

int fail(const Status& st) {
  std::fprintf(stderr, "pianola bench collector: %s\n", st.message().c_str());
  return 1;
}

// A network of the policy registry's first architecture at its default sizes, N(0, 0.05) weights.
Result<std::unique_ptr<policy::Policy>> random_policy(int obs_dim, int act_dim, uint64_t seed) {
  const auto arch = policy::policy_registry().front();
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.05f);
  std::vector<Tensor> tensors;
  for (const auto& shape : arch.tensor_shapes(obs_dim, act_dim)) {
    Tensor t;
    t.name = shape.name;
    t.shape = shape.shape;
    size_t count = 1;
    for (uint32_t d : shape.shape) count *= d;
    t.values.resize(count);
    for (float& v : t.values) v = n(rng);
    tensors.push_back(std::move(t));
  }
  return policy::load_policy(arch.name, tensors);
}

struct Setup {
  JobSpec spec;
  std::shared_ptr<const music::NoteTrajectory> clip;
  std::unique_ptr<env::PianoEnv> env;
  std::unique_ptr<policy::Policy> student;
};

Result<Setup> make_setup(const std::string& song_name) {
  auto song = music::find_builtin_song(song_name);
  if (!song) return invalid_argument("no built-in song '" + song_name + "'");
  auto full = music::make_trajectory(*song);
  if (!full.ok()) return full.status();
  Setup s;
  s.spec.job_id = "bench-collector";
  s.spec.kind = JobKind::kDagger;
  s.spec.song_spec = *song;
  s.spec.clip_spec = music::split_clips(*full, song->song_id).at(0);
  s.spec.config = "dagger.expert_job = bench-expert\ndagger.max_unacked = 100000\n";
  auto clip = music::clip_trajectory(*song, s.spec.clip_spec);
  if (!clip.ok()) return clip.status();
  s.clip = std::make_shared<const music::NoteTrajectory>(std::move(clip).value());
  auto scene = env::build_scene(env::SceneConfig{});
  if (!scene.ok()) return scene.status();
  s.env = std::make_unique<env::PianoEnv>(*scene, env::TaskConfig{});
  s.spec.state_dim = static_cast<uint32_t>(s.env->dims().state);
  s.spec.action_dim = static_cast<uint32_t>(s.env->action_dim());
  auto student = random_policy(s.env->observation_dim(), s.env->action_dim(), 1);
  if (!student.ok()) return student.status();
  s.student = std::move(student).value();
  return s;
}

// The plain actor's per-step work: a Transition, sent in batches of 32.
uint64_t actor_episode(Setup& s, Publisher<TransitionBatch>& pub, uint64_t seed) {
  TransitionBatch batch;
  batch.job_id = s.spec.job_id;
  batch.actor_id = "bench";
  rollout::EpisodeOptions eo;
  eo.seed = seed;
  eo.on_step = [&](const rollout::StepView& step) {
    Transition& t = batch.transitions.emplace_back();
    t.job_id = batch.job_id;
    t.actor_id = batch.actor_id;
    t.step = static_cast<uint32_t>(step.t);
    t.state.assign(step.observation.begin() + kGoalDim, step.observation.end());
    t.action.assign(step.action.begin(), step.action.end());
    t.reward = step.result.reward;
    t.next_state.assign(step.next_observation.begin() + kGoalDim, step.next_observation.end());
    t.truncated = step.result.truncated;
    if (batch.transitions.size() == static_cast<size_t>(kDefaultTransitionBatch) || step.done) {
      (void)pub.write(batch);
      batch.transitions.clear();
    }
  };
  return static_cast<uint64_t>(rollout::run_episode(*s.env, s.clip, rollout::sampled_actions(*s.student), eo).steps);
}

// The collector's: everything the DaggerSink does around the same episode.
uint64_t collector_episode(Setup& s, collector::DaggerSink& sink, uint64_t episode) {
  sink.begin_episode(actor::EpisodeStart{episode, episode, 1, false});
  rollout::EpisodeOptions eo;
  eo.seed = episode;
  eo.on_step = [&](const rollout::StepView& step) {
    sink.add(step);
    if (step.done) (void)sink.flush();
  };
  const auto r = rollout::run_episode(*s.env, s.clip, rollout::sampled_actions(*s.student), eo);
  sink.end_episode(r);
  return static_cast<uint64_t>(r.steps);
}

}  // namespace

int bench_collector_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, true);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str());
    return 0;
  }
  auto seconds = args->get_double("seconds", 12.0);
  if (!seconds.ok()) return fail(seconds.status());
  auto setup = make_setup(args->get_or("builtin", "c_major_scale_right"));
  if (!setup.ok()) return fail(setup.status());
  Setup& s = *setup;
  cpu_set_t set;  // one core: the figure is per core
  CPU_ZERO(&set);
  CPU_SET(sched_getcpu(), &set);
  sched_setaffinity(0, sizeof set, &set);
  auto bus = Bus::open(args->bus_options());
  if (!bus.ok()) return fail(bus.status());
  auto tr = (*bus)->publisher<TransitionBatch>(topics::kTransitions);
  if (!tr.ok()) return fail(tr.status());
  auto expert = random_policy(s.env->observation_dim(), s.env->action_dim(), 2);
  if (!expert.ok()) return fail(expert.status());
  collector::DaggerSink sink("bench");
  collector::ExpertInfo info;
  info.job_id = "bench-expert";
  if (Status st = sink.open_with_expert(**bus, s.spec, *s.env, s.clip, std::move(expert).value(), info); !st.ok())
    return fail(st);

  const int rounds = 6;
  const double per_round = *seconds / (2 * rounds);
  double t_actor = 0, t_collector = 0;
  uint64_t n_actor = 0, n_collector = 0, episode = 0;
  for (int r = 0; r < rounds; ++r) {
    for (int which = 0; which < 2; ++which) {
      const auto t0 = Clock::now();
      double dt = 0;
      while (dt < per_round) {
        ++episode;
        if (which == 0)
          n_actor += actor_episode(s, *tr, episode);
        else
          n_collector += collector_episode(s, sink, episode);
        dt = std::chrono::duration<double>(Clock::now() - t0).count();
      }
      (which == 0 ? t_actor : t_collector) += dt;
    }
  }
  const double a = static_cast<double>(n_actor) / t_actor, c = static_cast<double>(n_collector) / t_collector;
  const double overhead_us = 1e6 * (1.0 / c - 1.0 / a);
  if (args->has("json")) {
    std::printf(
        "{\"clip_steps\":%d,\"actor_steps_per_s\":%.1f,\"collector_steps_per_s\":%.1f,\"ratio\":%.4f,"
        "\"collector_overhead_us_per_step\":%.2f,\"target\":0.9,\"met\":%s}\n",
        s.clip->num_steps(), a, c, c / a, overhead_us, c / a >= 0.9 ? "true" : "false");
  } else {
    std::printf("clip: %s clip 0 (%d steps); %d alternating rounds of %.1f s each\n", s.spec.song_spec.title.c_str(),
                s.clip->num_steps(), rounds, per_round);
    std::printf("plain actor  %8.1f env steps/s\ncollector    %8.1f env steps/s  (%.1f us more per step)\n", a, c,
                overhead_us);
    std::printf("collector / actor: %.3f (target >= 0.9: %s)\n", c / a, c / a >= 0.9 ? "met" : "NOT met");
  }
  return 0;
}

}  // namespace pianola
