#include "collector/dagger_sink.h"

#include <algorithm>
#include <cstdio>

#include "actors/env/metrics.h"
#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/dds/topics.h"
#include "common/policy/registry.h"
#include "common/process.h"

namespace pianola::collector {

using Clock = std::chrono::steady_clock;

DaggerSink::DaggerSink(std::string collector_id) : collector_id_(std::move(collector_id)) {}
DaggerSink::~DaggerSink() = default;

Status DaggerSink::open(Bus& bus, const JobSpec& spec, env::PianoEnv& env,
                        std::shared_ptr<const music::NoteTrajectory> clip) {
  PIANOLA_RETURN_IF_ERROR(configure(spec, env, std::move(clip)));
  auto verdicts = bus.publisher<ExpertVerdict>(topics::kExpertVerdicts);
  if (!verdicts.ok()) return verdicts.status();
  verdict_pub_ = std::move(verdicts).value();
  Status st = load_expert(bus, spec);
  if (st.ok()) st = evaluate_expert(env);
  send_verdict(st);
  PIANOLA_RETURN_IF_ERROR(st);
  return open_endpoints(bus);
}

// Tells the job's learner what became of the expert. A decisive refusal (a checkpoint that is not
// an expert's, or one below the floor; not a store that is not up yet) fails the job there, so it
// waits until the learner has it.
void DaggerSink::send_verdict(const Status& st) {
  const bool decisive = st.code() == ErrorCode::kInvalidArgument || st.code() == ErrorCode::kCorrupt;
  if (!st.ok() && !decisive) return;
  ExpertVerdict v;
  v.job_id = spec_.job_id;
  v.collector_id = collector_id_;
  v.expert_job = settings_.expert_job;
  v.expert_version = expert_.version;
  v.expert_f1 = std::clamp(expert_.f1, 0.0f, 1.0f);
  v.min_expert_f1 = static_cast<float>(settings_.min_expert_f1);
  v.accepted = st.ok();
  v.reason = st.ok() ? "" : st.message();
  v.unix_s = unix_now();
  if (!st.ok()) (void)verdict_pub_.wait_for_readers(1, std::chrono::seconds(5));
  if (const Status w = verdict_pub_.write(v); !w.ok())
    log_line(LogLevel::kWarn, "collector " + collector_id_, "expert verdict not sent: " + w.message());
  if (!st.ok()) (void)verdict_pub_.wait_for_acks(std::chrono::seconds(5));
}

Status DaggerSink::open_with_expert(Bus& bus, const JobSpec& spec, env::PianoEnv& env,
                                    std::shared_ptr<const music::NoteTrajectory> clip,
                                    std::unique_ptr<policy::Policy> expert, const ExpertInfo& info) {
  PIANOLA_RETURN_IF_ERROR(configure(spec, env, std::move(clip)));
  expert_policy_ = std::move(expert);
  expert_ = info;
  return open_endpoints(bus);
}

Status DaggerSink::configure(const JobSpec& spec, env::PianoEnv& env,
                             std::shared_ptr<const music::NoteTrajectory> clip) {
  spec_ = spec;
  env_ = &env;
  clip_ = std::move(clip);
  auto kv = parse_key_values(spec.config, "the config of job '" + spec.job_id + "'");
  if (!kv.ok()) return kv.status();
  auto settings = DaggerConfig::from_key_values(*kv);
  if (!settings.ok()) return settings.status().with_context("dagger job '" + spec.job_id + "'");
  PIANOLA_RETURN_IF_ERROR(settings->require_expert().with_context("dagger job '" + spec.job_id + "'"));
  settings_ = std::move(settings).value();
  label_.resize(static_cast<size_t>(spec.action_dim));
  return Status::success();
}

Status DaggerSink::open_endpoints(Bus& bus) {
  auto pub = bus.publisher<LabelledSteps>(topics::kLabelledSteps);
  if (!pub.ok()) return pub.status();
  pub_ = std::move(pub).value();
  return follow_acks(bus);
}

// The expert job's newest checkpoint over DDS, its "policy/" tensors through the registry.
Status DaggerSink::load_expert(Bus& bus, const JobSpec& spec) {
  const std::string& job = settings_.expert_job;
  CheckpointManifest manifest;
  auto bytes =
      pull_checkpoint(bus, job, std::nullopt,
                      std::chrono::milliseconds(static_cast<int64_t>(1000 * settings_.expert_wait_s)), &manifest);
  if (!bytes.ok())
    return bytes.status().with_context("the expert of dagger job '" + spec.job_id + "' (specialist '" + job +
                                       "'): is its learner or a checkpoint store (`pianola ckpt serve`) running?");
  const std::string what = "the expert checkpoint of '" + job + "' v" + std::to_string(manifest.version);
  auto archive = decode_archive(*bytes, what);
  if (!archive.ok()) return archive.status();
  auto policy = policy::load_checkpoint_policy(*archive, what);
  if (!policy.ok()) return policy.status();
  if ((*policy)->observation_dim() != kGoalDim + static_cast<int>(spec.state_dim) ||
      (*policy)->action_dim() != static_cast<int>(spec.action_dim))
    return invalid_argument(what + " plays observations of " + std::to_string((*policy)->observation_dim()) +
                            " and actions of " + std::to_string((*policy)->action_dim()) +
                            " floats, but the dagger job's hand has " +
                            std::to_string(kGoalDim + static_cast<int>(spec.state_dim)) + " and " +
                            std::to_string(spec.action_dim) + ": give a specialist of the same hand");
  expert_policy_ = std::move(policy).value();
  expert_.job_id = job;
  expert_.version = manifest.version;
  expert_.sha256 = manifest.sha256;
  return Status::success();
}

// One episode of the expert's mean action on the clip (deterministic): its F1 against the floor.
Status DaggerSink::evaluate_expert(env::PianoEnv& env) {
  const auto r = rollout::run_episode(env, clip_, rollout::mean_actions(*expert_policy_), rollout::EpisodeOptions{});
  expert_.f1 = static_cast<float>(r.metrics.f1);
  expert_.episode_return = r.episode_return;
  char line[256];
  std::snprintf(line, sizeof line, "expert '%s' v%llu plays the clip at F1 %.3f (return %.1f; floor %.2f)",
                expert_.job_id.c_str(), static_cast<unsigned long long>(expert_.version), expert_.f1,
                expert_.episode_return, settings_.min_expert_f1);
  log_line(LogLevel::kInfo, "collector " + collector_id_, line);
  if (expert_.f1 < settings_.min_expert_f1) {
    std::snprintf(line, sizeof line,
                  "expert '%s' plays its clip at F1 %.3f, below dagger.min_expert_f1 %.2f: it is not used as an "
                  "expert (train the specialist further, or lower the floor)",
                  expert_.job_id.c_str(), expert_.f1, settings_.min_expert_f1);
    return invalid_argument(line);
  }
  return Status::success();
}

Status DaggerSink::follow_acks(Bus& bus) {
  SubscribeOptions<DatasetAck> opts;
  opts.want = [this](const DatasetAck& a) { return a.job_id == spec_.job_id; };
  auto sub = bus.subscribe<DatasetAck>(
      topics::kDatasetAcks, [this](const DatasetAck& a) { on_ack(a); }, opts);
  if (!sub.ok()) return sub.status();
  ack_sub_ = std::move(sub).value();
  return Status::success();
}

void DaggerSink::on_ack(const DatasetAck& ack) {
  std::lock_guard lock(unacked_mu_);
  for (const std::string& id : ack.trajectory_ids)
    std::erase_if(unacked_, [&](const Unacked& u) { return u.id == id; });
}

void DaggerSink::warmup_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
  expert_policy_->sample_action(obs, rng, action);
}

void DaggerSink::begin_episode(const actor::EpisodeStart& start) {
  episode_ = start;
  return_sum_ = f1_sum_ = 0;
  trajectory_.clear();
  chunk_ = LabelledSteps{};
  start_chunk();
}

// A fresh chunk continuing the episode: the trajectory's constant fields, empty columns.
void DaggerSink::start_chunk() {
  const uint32_t next = chunk_.first_step + chunk_.num_steps;
  LabelledSteps c;
  c.job_id = spec_.job_id;
  c.collector_id = collector_id_;
  c.trajectory_id = collector_id_ + "/" + std::to_string(episode_.episode);
  c.seed = episode_.seed;
  c.expert_acted = episode_.warmup;
  c.policy_version = episode_.warmup ? 0 : episode_.policy_version;
  c.round = static_cast<uint32_t>(c.policy_version);
  c.clip_index = spec_.clip_spec.index;
  c.first_step = next;
  c.expert_f1 = expert_.f1;
  c.expert_job = expert_.job_id;
  c.expert_version = expert_.version;
  c.expert_sha256 = expert_.sha256;
  chunk_ = std::move(c);
}

// The expert's label for the state the acting policy saw, and the step's score.
void DaggerSink::add(const rollout::StepView& step) {
  if (chunk_.num_steps == static_cast<uint32_t>(kDefaultLabelledChunk)) (void)flush();
  expert_policy_->mean_action(step.observation, label_);
  chunk_.states.insert(chunk_.states.end(), step.observation.begin() + kGoalDim, step.observation.end());
  chunk_.expert_actions.insert(chunk_.expert_actions.end(), label_.begin(), label_.end());
  chunk_.actions.insert(chunk_.actions.end(), step.action.begin(), step.action.end());
  chunk_.rewards.push_back(step.result.reward);
  const float f1 = static_cast<float>(env::score_step(clip_->step(step.t).keys, env_->pressed()).f1);
  chunk_.step_f1.push_back(f1);
  return_sum_ += step.result.reward;
  f1_sum_ += f1;
  ++chunk_.num_steps;
  next_state_.assign(step.next_observation.begin() + kGoalDim, step.next_observation.end());
  if (!step.done) return;
  chunk_.last = true;
  chunk_.terminal = step.result.terminal;
  chunk_.total_steps = chunk_.first_step + chunk_.num_steps;
  chunk_.episode_return = return_sum_;
  chunk_.f1 = static_cast<float>(f1_sum_ / chunk_.total_steps);
}

size_t DaggerSink::flush() {
  if (chunk_.num_steps == 0) return 0;
  chunk_.states.insert(chunk_.states.end(), next_state_.begin(), next_state_.end());
  const size_t n = chunk_.num_steps;
  send(chunk_);
  trajectory_.push_back(chunk_);
  start_chunk();
  return n;
}

void DaggerSink::send(LabelledSteps& chunk) {
  const Status st = pub_.write(chunk);
  if (!st.ok())
    dropped_log_.log(LogLevel::kWarn, "collector " + collector_id_,
                     "steps of " + chunk.trajectory_id + " not sent: " + st.message());
}

// The finished trajectory waits for a recorder's acknowledgement.
void DaggerSink::end_episode(const rollout::EpisodeResult& /*result*/) {
  if (trajectory_.empty() || !trajectory_.back().last) return;
  std::lock_guard lock(unacked_mu_);
  unacked_.push_back(Unacked{trajectory_.back().trajectory_id, std::move(trajectory_), Clock::now()});
  trajectory_.clear();
  while (static_cast<int>(unacked_.size()) > settings_.max_unacked) {
    dropped_log_.log(LogLevel::kWarn, "collector " + collector_id_,
                     "no recorder acknowledged " + unacked_.front().id + " (is `pianola dataset record` running?): " +
                         "dropping it from the resend queue of " + std::to_string(settings_.max_unacked));
    unacked_.pop_front();
  }
}

// Trajectories unacknowledged for resend_s go out again, marked resent (the learner skips them).
void DaggerSink::poll() {
  const auto now = Clock::now();
  std::lock_guard lock(unacked_mu_);
  for (Unacked& u : unacked_) {
    if (now - u.sent < std::chrono::duration<double>(settings_.resend_s)) continue;
    for (LabelledSteps& c : u.chunks) {
      c.resent = true;
      send(c);
    }
    u.sent = now;
  }
}

size_t DaggerSink::unacked() const {
  std::lock_guard lock(unacked_mu_);
  return unacked_.size();
}

}  // namespace pianola::collector
