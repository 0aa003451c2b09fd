#include "actors/worker/actor.h"

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <unistd.h>

#include "actors/env/config.h"
#include "common/policy/policy.h"
#include "common/checkpoint/archive.h"
#include "common/hash.h"
#include "common/log.h"
#include "common/process.h"
#include "common/dds/topics.h"
#include "common/scheduling/client.h"

namespace pianola::actor {
namespace {

using Clock = std::chrono::steady_clock;

// The latest policy of the job, replaced from the DDS callback, read by the stepping thread.
struct PolicySlot {
  std::mutex mu;
  std::condition_variable cv;
  std::shared_ptr<policy::MlpPolicy> policy;
  uint64_t version = 0;
  uint64_t env_steps = 0;
  bool fresh = false;
};

}  // namespace

uint64_t episode_seed(uint64_t run_seed, const std::string& job_id, const std::string& actor_id, uint64_t episode) {
  return splitmix64(splitmix64(splitmix64(run_seed) ^ fnv1a64(job_id)) ^ fnv1a64(actor_id)) ^ splitmix64(episode);
}

Status run_actor(Bus& bus, const ActorOptions& o, ShutdownSignal& shutdown) {
  const std::string who = "actor " + o.actor_id;
  auto stopping = [&] { return shutdown.requested() || (o.stop && o.stop()); };
  // 1. The job.
  std::mutex job_mu;
  std::condition_variable job_cv;
  std::optional<JobSpec> job;
  SubscribeOptions<JobSpec> job_opts;
  job_opts.want = [&](const JobSpec& j) { return j.job_id == o.job_id; };
  auto job_sub = bus.subscribe<JobSpec>(
      topics::kJobs,
      [&](const JobSpec& j) {
        std::lock_guard lock(job_mu);
        job = j;
        job_cv.notify_all();
      },
      job_opts);
  if (!job_sub.ok()) return job_sub.status();
  {
    std::unique_lock lock(job_mu);
    const auto deadline =
        Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.job_wait_s));
    while (!job && !stopping()) {
      if (job_cv.wait_until(lock, std::min(deadline, Clock::now() + std::chrono::milliseconds(200))) ==
              std::cv_status::timeout &&
          Clock::now() >= deadline) {
        return not_found("job '" + o.job_id + "' was not announced on " + std::string(topics::kJobs) + " within " +
                         std::to_string(o.job_wait_s) +
                         " s: is its learner (or the scheduler) running on this domain?");
      }
    }
    if (!job) return Status::success();
  }
  const JobSpec spec = *job;
  auto kv = parse_key_values(spec.config, "the config of job '" + spec.job_id + "'");
  if (!kv.ok()) return kv.status();
  auto settings = env::EnvSettings::from_key_values(*kv);
  if (!settings.ok()) return settings.status().with_context("job '" + spec.job_id + "'");
  int64_t warmup = 5000;
  if (auto it = kv->find("droq.warmup_steps"); it != kv->end()) warmup = std::atoll(it->second.c_str());
  auto traj = music::clip_trajectory(spec.song_spec, spec.clip_spec);
  if (!traj.ok()) return traj.status().with_context("job '" + spec.job_id + "'");
  auto trajectory = std::make_shared<const music::NoteTrajectory>(std::move(traj).value());
  auto scene = env::build_scene(settings->scene);
  if (!scene.ok()) return scene.status();
  env::PianoEnv penv(*scene, settings->task);
  const int obs_dim = penv.observation_dim(), act_dim = penv.action_dim();

  // 2. The policy.
  PolicySlot slot;
  LogRateLimiter bad_weights_log;
  SubscribeOptions<PolicyWeights> w_opts;
  w_opts.want = [&](const PolicyWeights& w) { return w.job_id == o.job_id; };
  auto w_sub = bus.subscribe<PolicyWeights>(
      topics::kWeights,
      [&](const PolicyWeights& w) {
        auto p = policy::MlpPolicy::from_tensors(w.tensors, w.architecture);
        if (!p.ok() || p->observation_dim() != obs_dim || p->action_dim() != act_dim) {
          bad_weights_log.log(LogLevel::kWarn, who,
                              "ignoring weights v" + std::to_string(w.version) + ": " +
                                  (p.ok() ? "dimensions do not match the task" : p.status().message()));
          return;
        }
        // Follow the topic: versions rise within one learner run, but a learner resumed from a
        // checkpoint continues from the checkpoint's version, which may be lower than what the
        // crashed one last published.
        std::lock_guard lock(slot.mu);
        slot.policy = std::make_shared<policy::MlpPolicy>(std::move(p).value());
        slot.version = w.version;
        slot.env_steps = w.env_steps;
        slot.fresh = true;
        slot.cv.notify_all();
      },
      w_opts);
  if (!w_sub.ok()) return w_sub.status();

  if (o.batch_steps < 1 || o.batch_steps > kMaxTransitionBatch)
    return invalid_argument("batch_steps must be 1.." + std::to_string(kMaxTransitionBatch) + ", got " +
                            std::to_string(o.batch_steps));
  auto tr_pub = bus.publisher<TransitionBatch>(topics::kTransitions);
  if (!tr_pub.ok()) return tr_pub.status();
  auto ep_pub = bus.publisher<EpisodeStats>(topics::kEpisodes);
  if (!ep_pub.ok()) return ep_pub.status();
  auto tel_pub = bus.publisher<ActorTelemetry>(topics::kActorTelemetry);
  if (!tel_pub.ok()) return tel_pub.status();

  log_line(LogLevel::kInfo, who,
           "job " + spec.job_id + ": song " + spec.song_spec.title + " clip " + std::to_string(spec.clip_spec.index) +
               " (" + std::to_string(trajectory->num_steps()) + " steps)");

  std::shared_ptr<policy::MlpPolicy> current;
  uint64_t version = 0, policy_env_steps = 0, env_steps = 0, episodes = 0, tel_steps = 0;
  double inference_s = 0;
  uint64_t inferences = 0;
  auto tel_time = Clock::now();
  const std::string host = host_name();
  std::vector<float> action(static_cast<size_t>(act_dim)), state(static_cast<size_t>(kStateDim));
  TransitionBatch batch;
  batch.job_id = spec.job_id;
  batch.actor_id = o.actor_id;
  batch.transitions.reserve(static_cast<size_t>(o.batch_steps));
  size_t pending = 0;  // transitions of `batch` in use; the vector keeps its elements' capacity
  auto send_batch = [&] {
    if (pending == 0) return;
    batch.transitions.resize(pending);
    const Status st = tr_pub->write(batch);
    if (!st.ok()) log_line(LogLevel::kWarn, who, std::to_string(pending) + " transitions not sent: " + st.message());
    pending = 0;
  };

  auto take_fresh = [&] {
    std::lock_guard lock(slot.mu);
    if (!slot.fresh) return;
    current = slot.policy;
    version = slot.version;
    policy_env_steps = slot.env_steps;
    slot.fresh = false;
  };

  while (!stopping() && (o.max_episodes == 0 || static_cast<int64_t>(episodes) < o.max_episodes)) {
    // Wait for a policy and a learner reading this job's transitions.
    bool waiting_logged = false;
    while (!stopping()) {
      take_fresh();
      if (current && tr_pub->matched_readers() > 0) break;
      if (!waiting_logged) {
        log_line(LogLevel::kInfo, who, "waiting for the learner of job " + spec.job_id);
        waiting_logged = true;
      }
      std::unique_lock lock(slot.mu);
      slot.cv.wait_for(lock, std::chrono::milliseconds(200));
    }
    if (stopping()) break;

    const uint64_t episode = episodes++;
    const bool eval = o.eval_only || (o.eval_every > 0 && (episode + 1) % static_cast<uint64_t>(o.eval_every) == 0);
    std::mt19937_64 rng(episode_seed(spec.seed, spec.job_id, o.actor_id, episode));
    std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
    const auto t0 = Clock::now();
    const uint64_t start_version = version;
    penv.reset(trajectory);
    float ret = 0;
    while (!penv.done() && !stopping()) {
      take_fresh();
      const auto obs = penv.observation();
      std::copy(obs.begin() + kGoalDim, obs.end(), state.begin());
      const bool warm = !eval && static_cast<int64_t>(policy_env_steps) < warmup;
      if (warm) {
        for (auto& a : action) a = uniform(rng);
      } else {
        const auto i0 = Clock::now();
        if (eval)
          current->mean_action(obs, action);
        else
          current->sample_action(obs, rng, action);
        inference_s += std::chrono::duration<double>(Clock::now() - i0).count();
        ++inferences;
      }
      const int t = penv.t();
      const env::StepResult r = penv.step(action);
      ret += r.reward;
      ++env_steps;
      ++tel_steps;
      if (!eval) {
        if (batch.transitions.size() <= pending) {  // a new element: the job's constant fields once
          Transition& fresh = batch.transitions.emplace_back();
          fresh.job_id = spec.job_id;
          fresh.actor_id = o.actor_id;
          fresh.clip_index = spec.clip_spec.index;
        }
        Transition& tr = batch.transitions[pending++];
        tr.episode = episode;
        tr.step = static_cast<uint32_t>(t);
        tr.policy_version = version;
        tr.state = state;
        tr.action = action;
        tr.reward = r.reward;
        const auto next = penv.observation();
        tr.next_state.assign(next.begin() + kGoalDim, next.end());
        tr.terminal = r.terminal;
        tr.truncated = r.truncated;
        if (static_cast<int>(pending) == o.batch_steps || penv.done()) send_batch();
      }
      if (Clock::now() - tel_time >= std::chrono::seconds(1)) {
        const double dt = std::chrono::duration<double>(Clock::now() - tel_time).count();
        ActorTelemetry tel;
        tel.actor_id = o.actor_id;
        tel.job_id = spec.job_id;
        tel.host = host;
        tel.policy_version = version;
        tel.env_steps = env_steps;
        tel.steps_per_s = static_cast<float>(static_cast<double>(tel_steps) / dt);
        tel.inference_ms = inferences ? static_cast<float>(1e3 * inference_s / static_cast<double>(inferences)) : 0.0f;
        tel.episodes = episodes;
        tel.unix_s = unix_now();
        (void)tel_pub->write(tel);
        tel_time = Clock::now();
        tel_steps = 0;
        inference_s = 0;
        inferences = 0;
      }
    }
    send_batch();             // what a shutdown mid-episode left
    if (!penv.done()) break;  // shut down mid-episode: no statistics for a partial episode
    const env::EpisodeMetrics m = penv.metrics();
    EpisodeStats es;
    es.job_id = spec.job_id;
    es.actor_id = o.actor_id;
    es.episode = episode;
    es.clip_index = spec.clip_spec.index;
    es.policy_version = start_version;
    es.mode = eval ? EpisodeMode::kEval : EpisodeMode::kExplore;
    es.steps = static_cast<uint32_t>(m.steps);
    es.episode_return = ret;
    es.f1 = static_cast<float>(m.f1);
    es.precision = static_cast<float>(m.precision);
    es.recall = static_cast<float>(m.recall);
    es.sustain_f1 = static_cast<float>(m.sustain_f1);
    es.terms = penv.episode_terms();
    es.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    (void)ep_pub->write(es);
  }
  return Status::success();
}

Status run_leased_actor(Bus& bus, const LeasedActorOptions& o, ShutdownSignal& shutdown) {
  scheduler::LeaseClientOptions co;
  co.worker_id = o.actor_id;
  co.role = WorkerRole::kActor;
  co.kinds = {JobKind::kSpecialist};
  co.host = host_name();
  auto client = scheduler::LeaseClient::create(bus, co);
  if (!client.ok()) return client.status();
  scheduler::LeaseClient& lease = **client;
  const std::string who = "actor " + o.actor_id;
  log_line(LogLevel::kInfo, who, "asking the scheduler for a job to feed");
  while (!shutdown.requested()) {
    auto grant = lease.acquire([&] { return shutdown.requested(); });
    if (!grant) break;
    log_line(LogLevel::kInfo, who, "feeding " + grant->job_id + " (lease " + grant->lease_id + ")");
    ActorOptions ao;
    ao.job_id = grant->job_id;
    ao.actor_id = o.actor_id;
    ao.eval_every = o.eval_every;
    ao.job_wait_s = o.job_wait_s;
    ao.stop = [&] { return lease.lost(); };
    const Status st = run_actor(bus, ao, shutdown);
    if (!st.ok() && !lease.lost()) {
      log_line(LogLevel::kWarn, who, grant->job_id + ": " + st.message() + "; asking again");
      shutdown.wait_for(std::chrono::seconds(1));
    }
  }
  return Status::success();
}

}  // namespace pianola::actor
