#include "actors/worker/actor.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <unistd.h>

#include "actors/env/config.h"
#include "actors/rollout/rollout.h"
#include "common/checkpoint/archive.h"
#include "common/config.h"
#include "common/dds/topics.h"
#include "common/hash.h"
#include "common/log.h"
#include "common/policy/registry.h"
#include "common/process.h"
#include "common/scheduling/client.h"

namespace pianola::actor {
namespace {

using Clock = std::chrono::steady_clock;

// The latest policy of the job, replaced from the DDS callback, read by the stepping thread.
struct PolicySlot {
  std::mutex mu;
  std::condition_variable cv;
  std::shared_ptr<policy::Policy> policy;
  uint64_t version = 0;
  uint64_t env_steps = 0;
  uint64_t learner_steps = 0;
  bool fresh = false;
};

// The latest InsertCredit of the job (the learner's insert limit), written by the DDS callback,
// read by the stepping thread. sent_at is the actor's own sent count when it arrived: what this
// actor sent since then is not in `inserts` yet.
struct CreditSlot {
  std::mutex mu;
  std::condition_variable cv;
  bool have = false;
  InsertCredit credit;
  uint64_t sent_at = 0;
};

// The job's warm-up: exploration actions stay uniform until the learner has consumed this many env
// steps (the learner's droq.warmup_steps; 5000 when the job's config does not say). The bounds are
// the droq table's (learner/droq_config.cpp), which actors, a floor below, cannot include.
Result<int64_t> warmup_steps(const std::map<std::string, std::string>& kv) {
  return config::config_int(kv, "droq.warmup_steps", 5000, 0, 1000000000);
}

// One run of run_actor: join the job, build its task, follow its weights, play episodes through the
// rollout and publish what they produce. Only the stepping thread calls the methods; the DDS
// callbacks touch the job and policy slots, under their mutexes.
class Actor {
 public:
  Actor(Bus& bus, const ActorOptions& options, ShutdownSignal& shutdown)
      : bus_(bus), o_(options), shutdown_(shutdown), who_("actor " + options.actor_id), host_(host_name()) {}

  Status run();

 private:
  bool stopping() const { return shutdown_.requested() || (o_.stop && o_.stop()); }
  bool episodes_left() const { return o_.max_episodes == 0 || static_cast<int64_t>(episodes_) < o_.max_episodes; }

  Result<bool> join_job();
  Status build_task();
  Status follow_weights();
  void on_weights(const PolicyWeights& w);
  Status follow_credit();
  bool credit_allows_locked() const;
  void hold_for_credit();
  Status open_publishers();
  void take_fresh();
  bool wait_for_learner();
  bool play_episode();
  void choose_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action, bool eval);
  void on_step(const rollout::StepView& step, uint64_t episode, bool eval);
  void add_transition(const rollout::StepView& step, uint64_t episode);
  void send_batch();
  void publish_telemetry_if_due();
  void publish_episode(const rollout::EpisodeResult& r, uint64_t episode, bool eval, uint64_t start_version,
                       Clock::time_point t0);

  Bus& bus_;
  const ActorOptions& o_;
  ShutdownSignal& shutdown_;
  const std::string who_;
  const std::string host_;

  // The job, as announced (written by the jobs callback) and as joined.
  std::mutex job_mu_;
  std::condition_variable job_cv_;
  std::optional<JobSpec> announced_;
  JobSpec spec_;
  int64_t warmup_ = 0;
  std::shared_ptr<const music::NoteTrajectory> trajectory_;
  std::unique_ptr<env::PianoEnv> env_;
  int obs_dim_ = 0, act_dim_ = 0;  // the task's, read by the weights callback once it is subscribed

  // The policy: the slot the weights callback fills, and the stepping thread's copy of it.
  PolicySlot slot_;
  CreditSlot credit_;
  std::atomic<uint64_t> sent_{0};  // transitions published (read by the credit callback)
  LogRateLimiter bad_weights_log_, held_log_;
  std::shared_ptr<policy::Policy> current_;
  uint64_t version_ = 0, policy_env_steps_ = 0, policy_learner_steps_ = 0;
  bool warmup_episode_ = false;  // with a sink: its warm-up policy acts this episode

  // What the actor publishes.
  Publisher<TransitionBatch> tr_pub_;
  Publisher<EpisodeStats> ep_pub_;
  Publisher<ActorTelemetry> tel_pub_;
  TransitionBatch batch_;
  size_t pending_ = 0;  // transitions of `batch_` in use; the vector keeps its elements' capacity
  uint64_t env_steps_ = 0, episodes_ = 0;
  // The current telemetry window.
  Clock::time_point tel_time_;
  uint64_t tel_steps_ = 0, inferences_ = 0;
  double inference_s_ = 0, credit_wait_s_ = 0;

  // Last, so that they are destroyed first: their callbacks write the state above.
  Subscription job_sub_, weights_sub_, credit_sub_;
};

Status Actor::run() {
  auto joined = join_job();
  if (!joined.ok()) return joined.status();
  if (!*joined) return Status::success();  // stopped before the job was announced
  PIANOLA_RETURN_IF_ERROR(build_task());
  PIANOLA_RETURN_IF_ERROR(follow_weights());
  PIANOLA_RETURN_IF_ERROR(follow_credit());
  PIANOLA_RETURN_IF_ERROR(open_publishers());
  log_line(LogLevel::kInfo, who_,
           "job " + spec_.job_id + ": song " + spec_.song_spec.title + " clip " +
               std::to_string(spec_.clip_spec.index) + " (" + std::to_string(trajectory_->num_steps()) + " steps)");
  tel_time_ = Clock::now();
  while (!stopping() && episodes_left()) {
    if (!wait_for_learner()) break;
    if (!play_episode()) break;  // shut down mid-episode
  }
  return Status::success();
}

// Subscribes to pianola/jobs and waits up to job_wait_s for this job's JobSpec. False: stopped first.
Result<bool> Actor::join_job() {
  SubscribeOptions<JobSpec> opts;
  opts.want = [this](const JobSpec& j) { return j.job_id == o_.job_id; };
  auto sub = bus_.subscribe<JobSpec>(
      topics::kJobs,
      [this](const JobSpec& j) {
        std::lock_guard lock(job_mu_);
        announced_ = j;
        job_cv_.notify_all();
      },
      opts);
  if (!sub.ok()) return sub.status();
  job_sub_ = std::move(sub).value();
  std::unique_lock lock(job_mu_);
  const auto deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o_.job_wait_s));
  while (!announced_ && !stopping()) {
    if (job_cv_.wait_until(lock, std::min(deadline, Clock::now() + std::chrono::milliseconds(200))) ==
            std::cv_status::timeout &&
        Clock::now() >= deadline) {
      return not_found("job '" + o_.job_id + "' was not announced on " + std::string(topics::kJobs) + " within " +
                       std::to_string(o_.job_wait_s) + " s: is its learner (or the scheduler) running on this domain?");
    }
  }
  if (!announced_) return false;
  spec_ = *announced_;
  return true;
}

// The job's task settings, warm-up, clip and env.
Status Actor::build_task() {
  auto kv = parse_key_values(spec_.config, "the config of job '" + spec_.job_id + "'");
  if (!kv.ok()) return kv.status();
  auto settings = env::EnvSettings::from_key_values(*kv);
  if (!settings.ok()) return settings.status().with_context("job '" + spec_.job_id + "'");
  auto warmup = warmup_steps(*kv);
  if (!warmup.ok()) return warmup.status().with_context("job '" + spec_.job_id + "'");
  warmup_ = *warmup;
  auto traj = music::clip_trajectory(spec_.song_spec, spec_.clip_spec);
  if (!traj.ok()) return traj.status().with_context("job '" + spec_.job_id + "'");
  trajectory_ = std::make_shared<const music::NoteTrajectory>(std::move(traj).value());
  auto scene = env::build_scene(settings->scene);
  if (!scene.ok()) return scene.status();
  env_ = std::make_unique<env::PianoEnv>(*scene, settings->task);
  obs_dim_ = env_->observation_dim();
  act_dim_ = env_->action_dim();
  const env::EnvDims dims = env_->dims();
  if (static_cast<uint32_t>(dims.state) != spec_.state_dim || static_cast<uint32_t>(dims.action) != spec_.action_dim)
    return invalid_argument("job '" + spec_.job_id + "' declares state " + std::to_string(spec_.state_dim) +
                            " and action " + std::to_string(spec_.action_dim) + ", but its hand (" +
                            settings->scene.hand + ") gives this actor state " + std::to_string(dims.state) +
                            " and action " + std::to_string(dims.action) + ": upgrade the older of actor and learner");
  return Status::success();
}

// Subscribes to pianola/weights for this job.
Status Actor::follow_weights() {
  SubscribeOptions<PolicyWeights> opts;
  opts.want = [this](const PolicyWeights& w) { return w.job_id == o_.job_id; };
  auto sub = bus_.subscribe<PolicyWeights>(
      topics::kWeights, [this](const PolicyWeights& w) { on_weights(w); }, opts);
  if (!sub.ok()) return sub.status();
  weights_sub_ = std::move(sub).value();
  return Status::success();
}

// The DDS callback: loads the weights through the policy registry and offers them to the stepping
// thread; weights that do not load or do not fit the task are logged and ignored.
void Actor::on_weights(const PolicyWeights& w) {
  auto p = policy::load_policy(w.architecture, w.tensors);
  if (!p.ok() || (*p)->observation_dim() != obs_dim_ || (*p)->action_dim() != act_dim_) {
    bad_weights_log_.log(LogLevel::kWarn, who_,
                         "ignoring weights v" + std::to_string(w.version) + ": " +
                             (p.ok() ? "dimensions do not match the task" : p.status().message()));
    return;
  }
  // Follow the topic: versions rise within one learner run, but a learner resumed from a checkpoint
  // continues from the checkpoint's version, which may be lower than what the crashed one last
  // published.
  std::lock_guard lock(slot_.mu);
  slot_.policy = std::move(p).value();
  slot_.version = w.version;
  slot_.env_steps = w.env_steps;
  slot_.learner_steps = w.learner_steps;
  slot_.fresh = true;
  slot_.cv.notify_all();
}

// Subscribes to pianola/credit for this job.
Status Actor::follow_credit() {
  SubscribeOptions<InsertCredit> opts;
  opts.want = [this](const InsertCredit& c) { return c.job_id == o_.job_id; };
  auto sub = bus_.subscribe<InsertCredit>(
      topics::kCredit,
      [this](const InsertCredit& c) {
        std::lock_guard lock(credit_.mu);
        credit_.credit = c;
        credit_.sent_at = sent_.load();
        credit_.have = true;
        credit_.cv.notify_all();
      },
      opts);
  if (!sub.ok()) return sub.status();
  credit_sub_ = std::move(sub).value();
  return Status::success();
}

// Whether one more transition fits this actor's share of the learner's credit: the room left,
// (insert_limit - inserts), split among the job's active actors, less what this actor sent or
// holds since the credit was written. No credit yet, or an unthrottled job: always. Under credit_.mu.
bool Actor::credit_allows_locked() const {
  const InsertCredit& c = credit_.credit;
  if (!credit_.have || !c.held) return true;
  if (c.insert_limit <= c.inserts) return false;
  const uint64_t share = std::max<uint64_t>(1, (c.insert_limit - c.inserts) / std::max<uint32_t>(1, c.actors));
  const size_t pending = o_.sink ? o_.sink->pending() : pending_;
  return sent_.load() + pending - credit_.sent_at < share;
}

// Holds the stepping thread while the learner's credit is used up (exploration steps only). The
// batch in hand is sent first: the learner needs it to make progress.
void Actor::hold_for_credit() {
  {
    std::lock_guard lock(credit_.mu);
    if (credit_allows_locked()) return;
  }
  send_batch();
  held_log_.log(LogLevel::kInfo, who_, "held back: the learner of " + spec_.job_id + " has enough data for now");
  auto t = Clock::now();
  bool allowed = false;
  while (!allowed && !stopping()) {
    {
      std::unique_lock lock(credit_.mu);
      allowed = credit_.cv.wait_for(lock, std::chrono::milliseconds(100), [&] { return credit_allows_locked(); });
    }
    const auto now = Clock::now();
    credit_wait_s_ += std::chrono::duration<double>(now - t).count();
    t = now;
    publish_telemetry_if_due();
    if (o_.sink) o_.sink->poll();  // resends go on while held (a learner gone for good holds forever)
  }
}

Status Actor::open_publishers() {
  if (o_.sink) {
    PIANOLA_RETURN_IF_ERROR(o_.sink->open(bus_, spec_, *env_, trajectory_));
  } else {
    auto tr = bus_.publisher<TransitionBatch>(topics::kTransitions);
    if (!tr.ok()) return tr.status();
    tr_pub_ = std::move(tr).value();
  }
  if (o_.batch_steps < 1 || o_.batch_steps > kMaxTransitionBatch)
    return invalid_argument("batch_steps must be 1.." + std::to_string(kMaxTransitionBatch) + ", got " +
                            std::to_string(o_.batch_steps));
  auto ep = bus_.publisher<EpisodeStats>(topics::kEpisodes);
  if (!ep.ok()) return ep.status();
  ep_pub_ = std::move(ep).value();
  auto tel = bus_.publisher<ActorTelemetry>(topics::kActorTelemetry);
  if (!tel.ok()) return tel.status();
  tel_pub_ = std::move(tel).value();
  batch_.job_id = spec_.job_id;
  batch_.actor_id = o_.actor_id;
  batch_.transitions.reserve(static_cast<size_t>(o_.batch_steps));
  return Status::success();
}

// Switches to the newest weights, if any arrived since the last call.
void Actor::take_fresh() {
  std::lock_guard lock(slot_.mu);
  if (!slot_.fresh) return;
  current_ = slot_.policy;
  version_ = slot_.version;
  policy_env_steps_ = slot_.env_steps;
  policy_learner_steps_ = slot_.learner_steps;
  slot_.fresh = false;
}

// Waits for a policy and a learner reading this job's transitions. False: stopping.
bool Actor::wait_for_learner() {
  bool waiting_logged = false;
  while (!stopping()) {
    take_fresh();
    if (current_ && (o_.sink ? o_.sink->matched_readers() : tr_pub_.matched_readers()) > 0) break;
    if (o_.sink) o_.sink->poll();
    if (!waiting_logged) {
      log_line(LogLevel::kInfo, who_, "waiting for the learner of job " + spec_.job_id);
      waiting_logged = true;
    }
    std::unique_lock lock(slot_.mu);
    slot_.cv.wait_for(lock, std::chrono::milliseconds(200));
  }
  return !stopping();
}

// One episode through the rollout, seeded from (run seed, job, actor, episode). False: stopped before
// its end (no statistics for a partial episode).
bool Actor::play_episode() {
  const uint64_t episode = episodes_++;
  const bool eval = o_.eval_only || (o_.eval_every > 0 && (episode + 1) % static_cast<uint64_t>(o_.eval_every) == 0);
  const auto t0 = Clock::now();
  take_fresh();  // an evaluation episode scores one weights version: the newest at its start
  const uint64_t start_version = version_;
  rollout::EpisodeOptions eo;
  eo.seed = episode_seed(spec_.seed, spec_.job_id, o_.actor_id, episode);
  eo.stop = [this] { return stopping(); };
  eo.on_step = [&](const rollout::StepView& step) { on_step(step, episode, eval); };
  if (o_.sink && !eval) {
    warmup_episode_ = o_.sink->warming_up(policy_learner_steps_);
    o_.sink->begin_episode(EpisodeStart{episode, eo.seed, version_, warmup_episode_});
  }
  const rollout::EpisodeResult r = rollout::run_episode(
      *env_, trajectory_,
      [&](std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
        choose_action(obs, rng, action, eval);
      },
      eo);
  send_batch();  // what a shutdown mid-episode left
  if (!r.complete) return false;
  if (o_.sink && !eval) {
    o_.sink->end_episode(r);
    o_.sink->poll();
  }
  publish_episode(r, episode, eval, start_version, t0);
  return true;
}

// Newer weights take over at this step. Uniform during the job's warm-up, the policy's mean in
// evaluation episodes, a policy sample otherwise.
void Actor::choose_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action, bool eval) {
  if (!eval) hold_for_credit();
  // Exploration switches to newer weights at the next step (fresher data); an evaluation episode,
  // and a sink's episode (warm-up, or the student it began with), keep the weights they began with.
  if (o_.sink && !eval) {
    if (warmup_episode_) return o_.sink->warmup_action(obs, rng, action);
  } else if (!eval) {
    take_fresh();
  }
  if (!o_.sink && !eval && static_cast<int64_t>(policy_env_steps_) < warmup_) {
    rollout::uniform_action(rng, action);
    return;
  }
  const auto i0 = Clock::now();
  if (eval)
    current_->mean_action(obs, action);
  else
    current_->sample_action(obs, rng, action);
  inference_s_ += std::chrono::duration<double>(Clock::now() - i0).count();
  ++inferences_;
}

void Actor::on_step(const rollout::StepView& step, uint64_t episode, bool eval) {
  ++env_steps_;
  ++tel_steps_;
  if (!eval && o_.sink) {
    o_.sink->add(step);
    if (step.done) send_batch();
  } else if (!eval) {
    add_transition(step, episode);
  }
  publish_telemetry_if_due();
}

// Appends the step to the batch (the 165-float state, not the goal window); sends the batch when it
// is full or the episode ended.
void Actor::add_transition(const rollout::StepView& step, uint64_t episode) {
  if (batch_.transitions.size() <= pending_) {  // a new element: the job's constant fields once
    Transition& fresh = batch_.transitions.emplace_back();
    fresh.job_id = spec_.job_id;
    fresh.actor_id = o_.actor_id;
    fresh.clip_index = spec_.clip_spec.index;
  }
  Transition& tr = batch_.transitions[pending_++];
  tr.episode = episode;
  tr.step = static_cast<uint32_t>(step.t);
  tr.policy_version = version_;
  tr.state.assign(step.observation.begin() + kGoalDim, step.observation.end());
  tr.action.assign(step.action.begin(), step.action.end());
  tr.reward = step.result.reward;
  tr.next_state.assign(step.next_observation.begin() + kGoalDim, step.next_observation.end());
  tr.terminal = step.result.terminal;
  tr.truncated = step.result.truncated;
  if (static_cast<int>(pending_) == o_.batch_steps || step.done) send_batch();
}

void Actor::send_batch() {
  if (o_.sink) {
    sent_ += o_.sink->flush();
    return;
  }
  if (pending_ == 0) return;
  batch_.transitions.resize(pending_);
  sent_ += pending_;  // before the write: a credit that counts these must not find them unsent
  const Status st = tr_pub_.write(batch_);
  if (!st.ok()) log_line(LogLevel::kWarn, who_, std::to_string(pending_) + " transitions not sent: " + st.message());
  pending_ = 0;
}

// An ActorTelemetry once a second: steps per second and mean inference time over the window.
void Actor::publish_telemetry_if_due() {
  if (Clock::now() - tel_time_ < std::chrono::seconds(1)) return;
  const double dt = std::chrono::duration<double>(Clock::now() - tel_time_).count();
  ActorTelemetry tel;
  tel.actor_id = o_.actor_id;
  tel.job_id = spec_.job_id;
  tel.host = host_;
  tel.policy_version = version_;
  tel.env_steps = env_steps_;
  tel.steps_per_s = static_cast<float>(static_cast<double>(tel_steps_) / dt);
  tel.inference_ms = inferences_ ? static_cast<float>(1e3 * inference_s_ / static_cast<double>(inferences_)) : 0.0f;
  tel.episodes = episodes_;
  tel.unix_s = unix_now();
  tel.credit_wait_fraction = static_cast<float>(std::min(1.0, credit_wait_s_ / dt));
  (void)tel_pub_.write(tel);
  tel_time_ = Clock::now();
  tel_steps_ = 0;
  inference_s_ = 0;
  inferences_ = 0;
  credit_wait_s_ = 0;
}

void Actor::publish_episode(const rollout::EpisodeResult& r, uint64_t episode, bool eval, uint64_t start_version,
                            Clock::time_point t0) {
  EpisodeStats es;
  es.job_id = spec_.job_id;
  es.actor_id = o_.actor_id;
  es.episode = episode;
  es.clip_index = spec_.clip_spec.index;
  es.policy_version = start_version;
  es.mode = eval ? EpisodeMode::kEval : EpisodeMode::kExplore;
  es.steps = static_cast<uint32_t>(r.metrics.steps);
  es.episode_return = static_cast<float>(r.episode_return);
  es.f1 = static_cast<float>(r.metrics.f1);
  es.precision = static_cast<float>(r.metrics.precision);
  es.recall = static_cast<float>(r.metrics.recall);
  es.sustain_f1 = static_cast<float>(r.metrics.sustain_f1);
  es.terms = r.terms;
  es.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  (void)ep_pub_.write(es);
}

}  // namespace

uint64_t episode_seed(uint64_t run_seed, const std::string& job_id, const std::string& actor_id, uint64_t episode) {
  return splitmix64(splitmix64(splitmix64(run_seed) ^ fnv1a64(job_id)) ^ fnv1a64(actor_id)) ^ splitmix64(episode);
}

Status run_actor(Bus& bus, const ActorOptions& options, ShutdownSignal& shutdown) {
  Actor actor(bus, options, shutdown);
  return actor.run();
}

Status run_leased_actor(Bus& bus, const LeasedActorOptions& o, ShutdownSignal& shutdown) {
  scheduler::LeaseClientOptions co;
  co.worker_id = o.actor_id;
  co.role = o.role;
  co.kinds = o.kinds;
  co.host = host_name();
  auto client = scheduler::LeaseClient::create(bus, co);
  if (!client.ok()) return client.status();
  scheduler::LeaseClient& lease = **client;
  const std::string who = std::string(role_name(o.role)) + " " + o.actor_id;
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
    if (o.make_sink) ao.sink = o.make_sink();
    const Status st = run_actor(bus, ao, shutdown);
    if (!st.ok() && !lease.lost()) {
      log_line(LogLevel::kWarn, who, grant->job_id + ": " + st.message() + "; asking again");
      shutdown.wait_for(std::chrono::seconds(1));
    }
  }
  return Status::success();
}

}  // namespace pianola::actor
