// The learner service: one LearnerService per run_learner call, the same for every algorithm.
// Set-up runs in dependency order (algorithm, clip, resume, data feed, DDS endpoints); then one
// training thread (the caller's) loops over stop check, one update, and the periodic work
// (telemetry, log, checkpoint). DDS callbacks (transitions, episodes) run on the bus's threads and
// touch only the thread-safe parts: the replay buffer, the limiter, the atomics, LagMeter and
// EvalTracker.
#include "learner/service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <random>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/dds/topics.h"
#include "common/log.h"
#include "common/music/trajectory.h"
#include "common/process.h"
#include "learner/algorithm.h"
#include "learner/blas_info.h"
#include "learner/checkpoints.h"
#include "learner/dagger_tracker.h"
#include "learner/rate_limiter.h"
#include "learner/registry.h"
#include "learner/replay.h"
#include "learner/service_config.h"
#include "learner/telemetry.h"

namespace pianola::learner {
namespace {

using Clock = std::chrono::steady_clock;

class LearnerService {
 public:
  LearnerService(Bus& bus, const LearnerOptions& options, ShutdownSignal& shutdown)
      : bus_(bus),
        o_(options),
        shutdown_(shutdown),
        who_("learner " + options.job_id),
        rng_(options.seed ^ 0x5eedull) {}
  LearnerService(const LearnerService&) = delete;  // DDS callbacks hold `this`
  LearnerService& operator=(const LearnerService&) = delete;

  Result<LearnerReport> run();

 private:
  // Set-up, in this order.
  Status build_algorithm();
  Status load_clip();
  Status resume();
  Status make_feed();
  void restore_replay();
  Status open_endpoints();
  Status announce_job();
  Status subscribe();
  void start();
  // DDS callbacks.
  void on_transitions(const TransitionBatch& batch);
  Invalid refusal(const Transition& t) const;
  void on_labelled(const LabelledSteps& chunk);
  void insert(const Transition& t, const std::string& sender);
  Status subscribe_dagger();
  // The training loop.
  bool stop_requested() const { return shutdown_.requested() || (o_.stop && o_.stop()); }
  bool held() const { return service_.collection == Collection::kHeld; }
  bool dagger() const { return o_.kind == JobKind::kDagger; }
  bool done(uint64_t env_steps);
  void train_step();
  void tick(uint64_t env_steps);
  void publish_telemetry(uint64_t env_steps, Clock::time_point now);
  void report_progress(uint64_t env_steps) const;
  void publish_weights();
  void publish_credit(Clock::time_point now, bool force);
  uint32_t active_actors(Clock::time_point now);
  double achieved_ratio() const;
  Status write_checkpoint();
  void write_replay();
  Archive checkpoint_archive(uint64_t env_steps) const;
  Result<LearnerReport> finish();
  void wait_for_recorder();
  void fill_dagger_report();
  std::string dagger_progress() const;
  // Counters.
  uint64_t env_steps() const { return env_steps_base_ + static_cast<uint64_t>(replay_->total_added()); }
  uint64_t dropped() const { return dropped_.load() + transitions_sub_.dropped() + labelled_sub_.dropped(); }

  Bus& bus_;
  const LearnerOptions& o_;
  ShutdownSignal& shutdown_;
  const std::string who_;

  std::unique_ptr<Algorithm> algorithm_;
  ServiceConfig service_;
  DataNeeds needs_;
  Clip clip_;
  std::shared_ptr<const music::NoteTrajectory> trajectory_;
  LearnerReport report_;
  uint64_t env_steps_base_ = 0, version_ = 0;  // version_: the newest weights published

  // The data feed: filled by DDS callbacks, sampled by the training thread.
  std::unique_ptr<ReplayBuffer> replay_;
  Clock::time_point replay_saved_at_{};  // the training thread's: write_replay's last save (epoch: none)
  double replay_save_s_ = 0;             // and how long it took
  std::unique_ptr<SamplesPerInsertLimiter> limiter_;
  std::atomic<uint64_t> current_version_{0};  // version_, for the callbacks
  std::atomic<uint64_t> dropped_{0};          // refused here (the subscription counts its own)
  LagMeter lag_;
  EvalTracker eval_;
  std::unique_ptr<DaggerTracker> dagger_;                // dagger jobs only
  std::map<std::string, std::string> announced_config_;  // the JobSpec's: o_.config (+ effective values, dagger)
  bool waiting_for_recorder_logged_ = false;
  LogRateLimiter drop_log_;
  std::mutex actors_mu_;
  std::map<std::string, Clock::time_point> actor_seen_;  // actors by their latest batch

  Publisher<JobSpec> job_pub_;
  Publisher<PolicyWeights> weights_pub_;
  Publisher<LearnerTelemetry> telemetry_pub_;
  Publisher<InsertCredit> credit_pub_;
  std::unique_ptr<CheckpointPublisher> checkpoint_pub_;

  // The training thread's.
  std::mt19937_64 rng_;
  Batch batch_;
  TelemetryWindow window_;
  std::string last_off_wire_;  // the previous window's stats that have no telemetry field
  Clock::time_point telemetry_time_, checkpoint_time_, log_time_, train_start_, credit_time_;
  int64_t credit_limit_sent_ = -1;  // the insert limit of the latest InsertCredit
  float recent_idle_ = 1;           // the latest telemetry window's idle fraction
  uint64_t updates_at_start_ = 0;   // the algorithm's update count when this run began (resumes count on)
  double blocked_at_train_start_ = 0, blocked0_ = 0;
  uint64_t since_publish_ = 0;
  bool training_started_ = false;

  // Last, so destroyed first: their callbacks use everything above.
  Subscription transitions_sub_, episodes_sub_, labelled_sub_, acks_sub_, verdicts_sub_;
};

Result<LearnerReport> LearnerService::run() {
  PIANOLA_RETURN_IF_ERROR(build_algorithm());
  PIANOLA_RETURN_IF_ERROR(load_clip());
  PIANOLA_RETURN_IF_ERROR(resume());
  PIANOLA_RETURN_IF_ERROR(make_feed());
  PIANOLA_RETURN_IF_ERROR(open_endpoints());
  start();
  while (!stop_requested()) {
    const uint64_t steps = env_steps();
    if (done(steps)) break;
    train_step();
    tick(steps);
  }
  auto report = finish();
  if (report.ok() && dagger_ && !dagger_->refusal().empty())
    return invalid_argument("dagger job '" + o_.job_id + "' fails: " + dagger_->refusal());
  return report;
}

// ---- set-up ----------------------------------------------------------------------------------

Status LearnerService::build_algorithm() {
  if (o_.state_dim <= 0 || o_.state_dim > kMaxStateDim || o_.action_dim <= 0 || o_.action_dim > kMaxActionDim)
    return invalid_argument("job '" + o_.job_id + "': transition sizes state " + std::to_string(o_.state_dim) +
                            " and action " + std::to_string(o_.action_dim) + " are not a hand's (1.." +
                            std::to_string(kMaxStateDim) + ", 1.." + std::to_string(kMaxActionDim) + ")");
  auto service = ServiceConfig::from_key_values(o_.config);
  if (!service.ok()) return service.status().with_context("job '" + o_.job_id + "'");
  service_ = std::move(service).value();
  announced_config_ = o_.config;
  auto algorithm = make_algorithm(o_.config, JobDims{kGoalDim + o_.state_dim, o_.action_dim}, o_.seed);
  if (!algorithm.ok()) return algorithm.status();
  algorithm_ = std::move(algorithm).value();
  needs_ = algorithm_->data_needs();
  if (!dagger()) return Status::success();
  auto dagger_config = DaggerConfig::from_key_values(o_.config);
  if (!dagger_config.ok()) return dagger_config.status().with_context("dagger job '" + o_.job_id + "'");
  PIANOLA_RETURN_IF_ERROR(dagger_config->require_expert().with_context("dagger job '" + o_.job_id + "'"));
  if (algorithm_->name() == "droq")
    return invalid_argument("dagger job '" + o_.job_id +
                            "' trains a student by behaviour cloning: set learner.algorithm = bc, not droq");
  dagger_ = std::make_unique<DaggerTracker>(*dagger_config);
  // A dagger job's data records every setting it was collected with (the recorder writes the
  // announced config into each shard): the algorithm's and the collection's effective values too.
  for (const auto& kv : {algorithm_->effective_config(), dagger_config->to_key_values()})
    for (const auto& [k, v] : kv) announced_config_.try_emplace(k, v);
  return Status::success();
}

Status LearnerService::load_clip() {
  auto full = music::make_trajectory(o_.song);
  if (!full.ok()) return full.status();
  const auto clips = music::split_clips(*full, o_.song.song_id);
  if (o_.clip_index >= clips.size()) {
    return invalid_argument("song '" + o_.song.title + "' has " + std::to_string(clips.size()) + " clips; clip " +
                            std::to_string(o_.clip_index) + " does not exist");
  }
  clip_ = clips[o_.clip_index];
  trajectory_ = std::make_shared<const music::NoteTrajectory>(
      full->slice(static_cast<int>(clip_.start_step), static_cast<int>(clip_.num_steps)));
  return Status::success();
}

// From the newest valid checkpoint of the job, if any: the algorithm's state and the counters.
Status LearnerService::resume() {
  auto point = read_resume_point(o_.checkpoint_dir, o_.job_id);
  if (!point.ok()) return point.status();
  if (!point->has_value()) return Status::success();
  const ResumePoint& p = **point;
  PIANOLA_RETURN_IF_ERROR(algorithm_->load_state(p.archive).with_context("resuming from " + p.path));
  if (dagger_) PIANOLA_RETURN_IF_ERROR(dagger_->restore(p.archive.metadata).with_context("resuming from " + p.path));
  env_steps_base_ = p.env_steps;
  version_ = p.version;
  current_version_ = version_;
  report_.resumed = true;
  report_.checkpoint_version = version_;
  log_line(LogLevel::kInfo, who_,
           "resumed from " + p.path + " (env steps " + std::to_string(env_steps_base_) + ", updates " +
               std::to_string(algorithm_->updates()) + ")");
  return Status::success();
}

// The replay buffer and its limiter, sized from the algorithm's data needs. A resumed job trains
// again after a few batches' worth of new transitions, not after a whole warm-up: on its restored
// replay buffer when there is one (restore_replay), so those few batches are not all it has. The
// insert slack (how far actors may run ahead of the ratio) is two actor batches, or 8 updates' worth
// of data at low ratios: small against a run's inserts (the achieved ratio converges to the
// configured one) and enough that the learner never waits for a batch still in flight.
Status LearnerService::make_feed() {
  if (needs_.source != DataNeeds::Source::kReplayTransitions)
    return invalid_argument("learning algorithm '" + algorithm_->name() + "' needs a data source this service lacks");
  replay_ = std::make_unique<ReplayBuffer>(needs_.replay_capacity, trajectory_, o_.state_dim, o_.action_dim);
  if (report_.resumed && o_.save_replay) restore_replay();
  const int64_t batch = needs_.batch_size;
  int64_t warmup = needs_.warmup_steps;
  if (dagger_)  // the paper's warm-up: whole expert trajectories of this clip
    warmup = static_cast<int64_t>(dagger_->config().warmup_trajectories) * static_cast<int64_t>(clip_.num_steps);
  const int64_t min_size = report_.resumed ? 4 * batch : std::max<int64_t>(warmup, batch);
  const auto slack =
      std::max<int64_t>(2 * kDefaultTransitionBatch, static_cast<int64_t>(std::ceil(8.0 / needs_.updates_per_step)));
  limiter_ = std::make_unique<SamplesPerInsertLimiter>(needs_.updates_per_step * static_cast<double>(batch), min_size,
                                                       4.0 * static_cast<double>(batch), slack);
  return Status::success();
}

// The replay file beside the resumed checkpoint. A missing, corrupt or mismatched one is logged and
// the buffer stays empty, as without one. Its transitions were counted in the checkpoint's env
// steps: the base is lowered by them so that env_steps() does not count them twice. A replay newer
// than the checkpoint (saved a moment after it, with the transitions that came in between; or the
// newest checkpoint was corrupt) holds more: env steps resume from its count, which is what came.
void LearnerService::restore_replay() {
  const std::string path = replay_file_path(o_.checkpoint_dir, o_.job_id);
  const auto start = Clock::now();
  const Status st = replay_->load(path);
  if (st.code() == ErrorCode::kNotFound) {
    log_line(LogLevel::kInfo, who_, "no replay file " + path + ": the replay buffer starts empty");
    return;
  }
  if (!st.ok()) {
    log_line(LogLevel::kWarn, who_, "replay buffer not restored, it starts empty: " + st.message());
    return;
  }
  env_steps_base_ -= std::min(env_steps_base_, static_cast<uint64_t>(replay_->total_added()));
  report_.replay_restored = replay_->size();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start).count();
  log_line(
      LogLevel::kInfo, who_,
      "restored " + std::to_string(replay_->size()) + " transitions from " + path + " (" + std::to_string(ms) + " ms)");
}

Status LearnerService::open_endpoints() {
  PIANOLA_RETURN_IF_ERROR(announce_job());
  auto weights = bus_.publisher<PolicyWeights>(topics::kWeights);
  if (!weights.ok()) return weights.status();
  weights_pub_ = std::move(weights).value();
  auto telemetry = bus_.publisher<LearnerTelemetry>(topics::kLearnerTelemetry);
  if (!telemetry.ok()) return telemetry.status();
  telemetry_pub_ = std::move(telemetry).value();
  auto credit = bus_.publisher<InsertCredit>(topics::kCredit);
  if (!credit.ok()) return credit.status();
  credit_pub_ = std::move(credit).value();
  auto checkpoints = CheckpointPublisher::create(bus_, o_.learner_id);
  if (!checkpoints.ok()) return checkpoints.status();
  checkpoint_pub_ = std::move(checkpoints).value();
  return subscribe();
}

Status LearnerService::announce_job() {
  JobSpec spec;
  spec.job_id = o_.job_id;
  spec.kind = o_.kind;
  spec.song_spec = o_.song;
  spec.clip_spec = clip_;
  spec.seed = o_.seed;
  spec.config = format_key_values(announced_config_);
  spec.max_policy_lag = o_.max_policy_lag;
  spec.owner = o_.learner_id;
  spec.state_dim = static_cast<uint32_t>(o_.state_dim);
  spec.action_dim = static_cast<uint32_t>(o_.action_dim);
  auto pub = bus_.publisher<JobSpec>(topics::kJobs);
  if (!pub.ok()) return pub.status();
  job_pub_ = std::move(pub).value();
  return job_pub_.write(spec);
}

Status LearnerService::subscribe() {
  if (dagger_) PIANOLA_RETURN_IF_ERROR(subscribe_dagger());
  SubscribeOptions<TransitionBatch> t_opts;
  t_opts.want = [this](const TransitionBatch& b) { return b.job_id == o_.job_id; };
  if (!dagger_) {
    auto t_sub = bus_.subscribe<TransitionBatch>(
        topics::kTransitions, [this](const TransitionBatch& b) { on_transitions(b); }, t_opts);
    if (!t_sub.ok()) return t_sub.status();
    transitions_sub_ = std::move(t_sub).value();
  }
  SubscribeOptions<EpisodeStats> e_opts;
  e_opts.want = [this](const EpisodeStats& e) { return e.job_id == o_.job_id; };
  auto e_sub = bus_.subscribe<EpisodeStats>(
      topics::kEpisodes,
      [this](const EpisodeStats& e) {
        eval_.record(e);
        if (dagger_ && e.mode == EpisodeMode::kEval) dagger_->record_eval(e.f1);
      },
      e_opts);
  if (!e_sub.ok()) return e_sub.status();
  episodes_sub_ = std::move(e_sub).value();
  return Status::success();
}

// The first weights go out before any update, so that actors can start the warm-up.
void LearnerService::start() {
  updates_at_start_ = algorithm_->updates();
  publish_weights();
  publish_credit(Clock::now(), true);
  std::string config;
  for (const auto& [k, v] : algorithm_->effective_config()) config += (config.empty() ? "" : ", ") + k + " = " + v;
  log_line(LogLevel::kInfo, who_, "algorithm " + algorithm_->name() + ": " + config);
  const BlasInfo blas = blas_info();
  log_line(LogLevel::kInfo, who_, "BLAS: " + blas.summary());
  if (!blas.warning.empty()) log_line(LogLevel::kWarn, who_, "BLAS: " + blas.warning);
  log_line(LogLevel::kInfo, who_,
           "training song " + o_.song.title + " clip " + std::to_string(clip_.index) + " (" +
               std::to_string(trajectory_->num_steps()) + " steps), budget " + std::to_string(o_.step_budget) +
               " env steps, " + std::to_string(needs_.updates_per_step) + " updates per env step (" +
               collection_name(service_.collection) + "), device " + algorithm_->device());
  const auto now = Clock::now();
  telemetry_time_ = checkpoint_time_ = log_time_ = now;
  train_start_ = now;  // idle time counts from the end of the warm-up; reset then
  blocked0_ = limiter_->blocked_seconds();
}

// ---- DDS callbacks ---------------------------------------------------------------------------

// Transitions: only this job's clip, not too stale. Counted when refused, never trained on. The
// bus has validated every transition of a batch (a malformed one drops the batch, counted there).
void LearnerService::on_transitions(const TransitionBatch& batch) {
  {
    std::lock_guard lock(actors_mu_);
    actor_seen_[batch.actor_id] = Clock::now();
  }
  for (const Transition& t : batch.transitions) {
    if (auto why = refusal(t)) {
      ++dropped_;
      drop_log_.log(LogLevel::kWarn, who_, "refused a transition from " + t.actor_id + ": " + *why);
      continue;
    }
    insert(t, t.actor_id);
  }
}

// Into the replay buffer (which checks sizes and the step), counted by the limiter; refused ones
// are counted and logged.
void LearnerService::insert(const Transition& t, const std::string& sender) {
  if (const Status st = replay_->add(t); !st.ok()) {
    ++dropped_;
    drop_log_.log(LogLevel::kWarn, who_, "refused a transition from " + sender + ": " + st.message());
    return;
  }
  const uint64_t current = current_version_.load();
  lag_.add(current - std::min(current, t.policy_version));
  limiter_->record_insert();
}

Status LearnerService::subscribe_dagger() {
  SubscribeOptions<LabelledSteps> l_opts;
  l_opts.want = [this](const LabelledSteps& c) { return c.job_id == o_.job_id; };
  auto l_sub = bus_.subscribe<LabelledSteps>(
      topics::kLabelledSteps, [this](const LabelledSteps& c) { on_labelled(c); }, l_opts);
  if (!l_sub.ok()) return l_sub.status();
  labelled_sub_ = std::move(l_sub).value();
  SubscribeOptions<DatasetAck> a_opts;
  a_opts.want = [this](const DatasetAck& a) { return a.job_id == o_.job_id; };
  auto a_sub = bus_.subscribe<DatasetAck>(
      topics::kDatasetAcks, [this](const DatasetAck& a) { dagger_->acknowledge(a); }, a_opts);
  if (!a_sub.ok()) return a_sub.status();
  acks_sub_ = std::move(a_sub).value();
  SubscribeOptions<ExpertVerdict> v_opts;
  v_opts.want = [this](const ExpertVerdict& v) { return v.job_id == o_.job_id; };
  auto v_sub = bus_.subscribe<ExpertVerdict>(
      topics::kExpertVerdicts, [this](const ExpertVerdict& v) { dagger_->record_verdict(v); }, v_opts);
  if (!v_sub.ok()) return v_sub.status();
  verdicts_sub_ = std::move(v_sub).value();
  return Status::success();
}

// A collector's relabelled steps: each becomes a replay transition whose action is the expert's
// label (what the student learns to imitate; DAgger trains on all data, so no staleness limit).
// Resent chunks (for a recorder that missed them) were trained on already and are skipped.
void LearnerService::on_labelled(const LabelledSteps& c) {
  if (c.resent) return;
  if (c.clip_index != clip_.index) {
    ++dropped_;
    drop_log_.log(LogLevel::kWarn, who_,
                  "refused steps of clip " + std::to_string(c.clip_index) + " from " + c.collector_id);
    return;
  }
  {
    std::lock_guard lock(actors_mu_);
    actor_seen_[c.collector_id] = Clock::now();
  }
  const size_t n = c.num_steps, sd = c.states.size() / (n + 1), ad = c.expert_actions.size() / n;
  Transition t;
  t.job_id = c.job_id;
  t.actor_id = c.collector_id;
  t.clip_index = c.clip_index;
  t.policy_version = c.policy_version;
  for (size_t i = 0; i < n; ++i) {
    t.step = c.first_step + static_cast<uint32_t>(i);
    t.state.assign(c.states.begin() + static_cast<std::ptrdiff_t>(i * sd),
                   c.states.begin() + static_cast<std::ptrdiff_t>((i + 1) * sd));
    t.next_state.assign(c.states.begin() + static_cast<std::ptrdiff_t>((i + 1) * sd),
                        c.states.begin() + static_cast<std::ptrdiff_t>((i + 2) * sd));
    t.action.assign(c.expert_actions.begin() + static_cast<std::ptrdiff_t>(i * ad),
                    c.expert_actions.begin() + static_cast<std::ptrdiff_t>((i + 1) * ad));
    t.reward = c.rewards[i];
    t.terminal = c.last && i + 1 == n && c.terminal;
    t.truncated = c.last && i + 1 == n && !c.terminal;
    insert(t, c.collector_id);
  }
  if (c.last) dagger_->record(c);
}

Invalid LearnerService::refusal(const Transition& t) const {
  if (t.clip_index != clip_.index)
    return "transition of clip " + std::to_string(t.clip_index) + ", not " + std::to_string(clip_.index);
  if (t.policy_version + o_.max_policy_lag < current_version_.load()) {
    return "stale policy v" + std::to_string(t.policy_version) + " (current v" +
           std::to_string(current_version_.load()) + ")";
  }
  return std::nullopt;
}

// ---- the training loop -----------------------------------------------------------------------

// The stop conditions besides shutdown: the step budget, or an evaluation episode at the target F1.
bool LearnerService::done(uint64_t env_steps) {
  bool done = report_.budget_spent =
      env_steps >= o_.step_budget || (o_.update_budget > 0 && algorithm_->updates() >= o_.update_budget);
  if (dagger_ && !dagger_->refusal().empty()) return true;  // no expert: run() fails the job
  if (dagger_) {
    report_.budget_spent = done = done || dagger_->budget_spent();
    if (dagger_->reached()) done = report_.reached_target = true;
  } else if (eval_.reached(o_.target_f1)) {
    done = report_.reached_target = true;
  }
  return done;
}

// One update when the limiter allows one within 100 ms (so that stop conditions are checked).
void LearnerService::train_step() {
  if (!limiter_->wait_to_sample(needs_.batch_size, std::chrono::milliseconds(100))) return;
  if (!training_started_) {
    training_started_ = true;
    train_start_ = Clock::now();
    blocked_at_train_start_ = limiter_->blocked_seconds();
    log_line(LogLevel::kInfo, who_, "warm-up done (" + std::to_string(replay_->size()) + " transitions), training");
  }
  replay_->sample(needs_.batch_size, rng_, batch_);
  window_.add(algorithm_->update(batch_));
  if (++since_publish_ >= static_cast<uint64_t>(o_.publish_every_updates)) {
    publish_weights();
    since_publish_ = 0;
  }
}

// The periodic work: telemetry every second, a log line every 10 s, a checkpoint every
// checkpoint_every_s once training has started (a failed one is logged; training goes on).
void LearnerService::tick(uint64_t env_steps) {
  const auto now = Clock::now();
  publish_credit(now, false);
  if (now - telemetry_time_ >= std::chrono::seconds(1)) publish_telemetry(env_steps, now);
  if (now - log_time_ >= std::chrono::seconds(10)) {
    char ratio[96];
    std::snprintf(ratio, sizeof ratio, ", %.3f updates per env step (target %.3f, %s)", achieved_ratio(),
                  needs_.updates_per_step, collection_name(service_.collection));
    log_line(LogLevel::kInfo, who_,
             "env steps " + std::to_string(env_steps) + ", updates " + std::to_string(algorithm_->updates()) + ratio +
                 ", weights v" + std::to_string(version_) + dagger_progress() + last_off_wire_);
    log_time_ = now;
  }
  if (training_started_ && now - checkpoint_time_ >= std::chrono::duration<double>(o_.checkpoint_every_s)) {
    const Status st = write_checkpoint();
    if (!st.ok()) log_line(LogLevel::kWarn, who_, "checkpoint failed (training continues): " + st.message());
    checkpoint_time_ = now;
  }
}

// ", trajectories 12 (5 expert), student return 310.2 / target 402.1, expert F1 0.91, 3 unrecorded".
std::string LearnerService::dagger_progress() const {
  if (!dagger_) return "";
  const DaggerTracker::Snapshot d = dagger_->snapshot();
  char line[320];
  std::snprintf(line, sizeof line,
                ", trajectories %llu (%llu expert), student return %.1f / target %.1f, student eval F1 %.3f / target "
                "%.3f (expert %.3f), %llu unrecorded",
                static_cast<unsigned long long>(d.trajectories), static_cast<unsigned long long>(d.expert_trajectories),
                d.best_student_return, d.target_return, d.best_student_eval_f1, d.target_f1, d.expert_f1,
                static_cast<unsigned long long>(d.unrecorded));
  return line;
}

void LearnerService::publish_telemetry(uint64_t env_steps, Clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - telemetry_time_).count();
  const double blocked = limiter_->blocked_seconds();
  LearnerTelemetry t;
  t.job_id = o_.job_id;
  t.learner_id = o_.learner_id;
  t.learner_steps = algorithm_->updates();
  t.env_steps = env_steps;
  t.replay_size = static_cast<uint64_t>(replay_->size());
  t.updates_per_s = static_cast<float>(static_cast<double>(window_.updates()) / dt);
  window_.fill(t);
  t.eval_f1 = static_cast<float>(eval_.snapshot().last_eval_f1);
  t.policy_lag = lag_.take_mean();
  t.idle_fraction = training_started_ ? static_cast<float>(std::min(1.0, (blocked - blocked0_) / dt)) : 1.0f;
  recent_idle_ = t.idle_fraction;
  t.dropped_samples = dropped();
  t.unix_s = unix_now();
  t.updates_per_insert = static_cast<float>(achieved_ratio());
  t.target_updates_per_insert = static_cast<float>(needs_.updates_per_step);
  t.held = held();
  if (dagger_) {
    const DaggerTracker::Snapshot d = dagger_->snapshot();
    t.dagger = true;
    t.trajectories = d.trajectories;
    t.expert_trajectories = d.expert_trajectories;
    t.trajectories_recorded = d.recorded;
    t.student_return = static_cast<float>(d.best_student_return);
    t.target_return = static_cast<float>(d.target_return);
    t.student_eval_f1 = d.best_student_eval_f1;
    t.target_eval_f1 = static_cast<float>(d.target_f1);
    t.expert_f1 = d.expert_f1;
  }
  (void)telemetry_pub_.write(t);
  report_progress(env_steps);
  blocked0_ = blocked;
  last_off_wire_ = window_.off_wire_summary();
  window_.reset();
  telemetry_time_ = now;
}

void LearnerService::report_progress(uint64_t env_steps) const {
  if (!o_.on_progress) return;
  LearnerProgress p;
  p.env_steps = env_steps;
  p.best_eval_f1 = static_cast<float>(std::max(0.0, eval_.snapshot().best_eval_f1));
  // A dagger job's evaluation episodes are its student's; the tracker keeps their best across resumes.
  if (dagger_) p.best_eval_f1 = std::max(p.best_eval_f1, dagger_->snapshot().best_student_eval_f1);
  p.checkpoint_version = report_.checkpoint_version;
  o_.on_progress(p);
}

void LearnerService::publish_weights() {
  PolicyTensors policy = algorithm_->policy();
  PolicyWeights w;
  w.job_id = o_.job_id;
  w.version = ++version_;
  w.learner_steps = algorithm_->updates();
  w.env_steps = env_steps();
  w.architecture = std::move(policy.architecture);
  w.tensors = std::move(policy.tensors);
  current_version_ = version_;
  const Status st = weights_pub_.write(w);
  if (!st.ok()) log_line(LogLevel::kWarn, who_, "weights not published: " + st.message());
}

// The insert side of the ratio, from tick() after every update or wait: the limit follows the
// updates; sent when it moved by a quarter of the slack or 100 ms passed (so an actor waiting for it never waits on a
// lost sample for long).
void LearnerService::publish_credit(Clock::time_point now, bool force) {
  const int64_t limit = limiter_->insert_limit();
  if (!force && limit - credit_limit_sent_ < std::max<int64_t>(1, limiter_->insert_slack() / 4) &&
      now - credit_time_ < std::chrono::milliseconds(100))
    return;
  InsertCredit c;
  c.job_id = o_.job_id;
  c.learner_id = o_.learner_id;
  c.inserts = static_cast<uint64_t>(limiter_->inserts());
  c.insert_limit = static_cast<uint64_t>(limit);
  c.updates = algorithm_->updates() - updates_at_start_;
  c.updates_per_insert = static_cast<float>(needs_.updates_per_step);
  c.achieved_updates_per_insert = static_cast<float>(achieved_ratio());
  c.learner_idle = recent_idle_;
  c.actors = active_actors(now);
  c.held = held();
  c.unix_s = unix_now();
  if (const Status st = credit_pub_.write(c); !st.ok())
    drop_log_.log(LogLevel::kWarn, who_, "insert credit not published: " + st.message());
  credit_limit_sent_ = limit;
  credit_time_ = now;
}

// Actors heard from in the last 5 s (at least 1): the credit is shared among them.
uint32_t LearnerService::active_actors(Clock::time_point now) {
  std::lock_guard lock(actors_mu_);
  uint32_t n = 0;
  for (auto it = actor_seen_.begin(); it != actor_seen_.end();) {
    if (now - it->second > std::chrono::seconds(5)) {
      it = actor_seen_.erase(it);
    } else {
      ++n;
      ++it;
    }
  }
  return std::max<uint32_t>(1, n);
}

// Updates of this run per transition inserted after the warm-up (0 before the first update).
double LearnerService::achieved_ratio() const {
  const int64_t data = limiter_->inserts() - limiter_->min_size_to_sample();
  const auto updates = static_cast<double>(algorithm_->updates() - updates_at_start_);
  return data > 0 ? updates / static_cast<double>(data) : 0.0;
}

// To <dir>/<job>/v<version>.pnl and over DDS.
Status LearnerService::write_checkpoint() {
  const uint64_t steps = env_steps();
  const auto bytes = encode_archive(checkpoint_archive(steps));
  auto path = store_checkpoint(o_.checkpoint_dir, o_.job_id, version_, bytes, o_.keep_checkpoints);
  if (!path.ok()) return path.status();
  const Status published = checkpoint_pub_->publish(o_.job_id, version_, algorithm_->updates(), steps, bytes);
  if (o_.save_replay) write_replay();
  PIANOLA_RETURN_IF_ERROR(published);
  report_.checkpoint_path = *path;
  report_.checkpoint_version = version_;
  return Status::success();
}

// To <dir>/<job>/replay.bin, after the checkpoint (a learner killed in between leaves the previous
// one, which resumes as well). A failure is logged: the checkpoint is written, and a resume without
// the replay only starts colder. Costs the training thread a copy under the replay's mutex and a
// write of the file (ReplayBuffer::save: 1485 bytes per transition for the reference task, about
// 1.5 s per 100k on a 2-core VM), so it is skipped at checkpoints that come sooner than 10 times
// the last save's length after it (at most ~10% of the thread's time; a full 1M buffer is saved
// every few minutes, not every 30 s), except when stopping (shutdown or options.stop: a resume is
// what follows).
void LearnerService::write_replay() {
  const auto start = Clock::now();
  if (replay_saved_at_ != Clock::time_point{} && !stop_requested() &&
      start - replay_saved_at_ < std::chrono::duration<double>(10 * replay_save_s_))
    return;
  const std::string path = replay_file_path(o_.checkpoint_dir, o_.job_id);
  if (const Status st = replay_->save(path); !st.ok()) {
    log_line(LogLevel::kWarn, who_, "replay buffer not saved (the checkpoint is): " + st.message());
    return;
  }
  replay_saved_at_ = Clock::now();
  replay_save_s_ = std::chrono::duration<double>(replay_saved_at_ - start).count();
  log_line(LogLevel::kDebug, who_,
           "replay buffer saved to " + path + " (" + std::to_string(replay_->size()) + " transitions, " +
               std::to_string(static_cast<int64_t>(1000 * replay_save_s_)) + " ms)");
}

// The algorithm's state, its policy as "policy/<name>" tensors, the job's config and the service's
// counters. These keys are what resume() and `pianola eval` read: keep them.
Archive LearnerService::checkpoint_archive(uint64_t env_steps) const {
  Archive a = algorithm_->save_state();
  PolicyTensors policy = algorithm_->policy();
  for (auto& t : policy.tensors) {
    t.name = "policy/" + t.name;
    a.tensors.push_back(std::move(t));
  }
  for (const auto& [k, v] : o_.config) a.metadata[k] = v;
  a.metadata["job_id"] = o_.job_id;
  a.metadata["version"] = std::to_string(version_);
  a.metadata["learner_steps"] = std::to_string(algorithm_->updates());
  a.metadata["env_steps"] = std::to_string(env_steps);
  a.metadata["song_id"] = o_.song.song_id;
  a.metadata["song_title"] = o_.song.title;
  a.metadata["clip_index"] = std::to_string(clip_.index);
  a.metadata["seed"] = std::to_string(o_.seed);
  a.metadata["policy.architecture"] = policy.architecture;
  a.metadata["created_unix_s"] = std::to_string(unix_now());
  if (dagger_)
    for (const auto& [k, v] : dagger_->to_metadata()) a.metadata[k] = v;
  return a;
}

// A dagger job is done once a recorder has every trajectory this learner trained on (collectors
// keep resending them until then): waits for its acknowledgements, or for a stop.
void LearnerService::wait_for_recorder() {
  if (!dagger_ || !report_.reached_target) return;
  while (!dagger_->wait_all_recorded(std::chrono::seconds(1))) {
    if (stop_requested()) {
      report_.reached_target = false;  // stopped before the data was safe: not a success
      return;
    }
    if (!waiting_for_recorder_logged_) {
      log_line(LogLevel::kInfo, who_,
               "target reached; waiting for a recorder (pianola dataset record DIR) to acknowledge " +
                   std::to_string(dagger_->snapshot().unrecorded) + " trajectories");
      waiting_for_recorder_logged_ = true;
    }
  }
}

void LearnerService::fill_dagger_report() {
  if (!dagger_) return;
  const DaggerTracker::Snapshot d = dagger_->snapshot();
  report_.dagger = true;
  report_.trajectories = d.trajectories;
  report_.expert_trajectories = d.expert_trajectories;
  report_.recorded = d.recorded;
  report_.unrecorded = d.unrecorded;
  report_.expert_return = d.expert_return;
  report_.target_return = d.target_return;
  report_.best_student_return = d.best_student_return;
  report_.best_student_f1 = d.best_student_f1;
  report_.best_student_eval_f1 = d.best_student_eval_f1;
  report_.target_f1_dagger = d.target_f1;
  report_.expert_f1 = d.expert_f1;
}

// Stopped (budget, target, shutdown or options.stop): the last weights and a checkpoint.
Result<LearnerReport> LearnerService::finish() {
  limiter_->close();
  wait_for_recorder();
  fill_dagger_report();
  if (since_publish_ > 0) publish_weights();
  PIANOLA_RETURN_IF_ERROR(write_checkpoint());
  report_.env_steps = env_steps();
  report_.updates = algorithm_->updates();
  report_.version = version_;
  report_.dropped = dropped();
  report_.step_budget = o_.step_budget;
  report_.update_budget = o_.update_budget;
  report_.target_f1 = o_.target_f1;
  report_.updates_per_insert = achieved_ratio();
  report_.target_updates_per_insert = needs_.updates_per_step;
  report_.collection = collection_name(service_.collection);
  const EvalTracker::Snapshot eval = eval_.snapshot();
  report_.last_eval_f1 = eval.last_eval_f1;
  report_.best_eval_f1 = eval.best_eval_f1;
  report_.last_return = eval.last_return;
  const double wall = std::chrono::duration<double>(Clock::now() - train_start_).count();
  report_.idle_fraction = training_started_ && wall > 0
                              ? std::min(1.0, (limiter_->blocked_seconds() - blocked_at_train_start_) / wall)
                              : 1.0;
  return report_;
}

}  // namespace

const char* run_outcome(const LearnerReport& r) {
  if (r.reached_target) return "succeeded";
  if (!r.budget_spent) return "stopped";
  return r.target_f1 > 0 || r.dagger ? "below_target" : "budget_spent";
}

Result<LearnerReport> run_learner(Bus& bus, const LearnerOptions& options, ShutdownSignal& shutdown) {
  LearnerService service(bus, options, shutdown);
  return service.run();
}

}  // namespace pianola::learner
