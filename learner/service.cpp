#include "learner/service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <random>
#include <thread>

#include "common/music/trajectory.h"
#include "common/policy/policy.h"
#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/log.h"
#include "common/process.h"
#include "common/dds/topics.h"
#include "learner/droq.h"
#include "learner/rate_limiter.h"
#include "learner/replay.h"

namespace pianola::learner {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

// v<version>.pnl -> version, or 0.
uint64_t file_version(const fs::path& p) { return checkpoint_file_version(p.filename().string()).value_or(0); }

std::vector<fs::path> checkpoint_files(const std::string& dir, const std::string& job) {
  std::vector<fs::path> files;
  std::error_code ec;
  const fs::path d = fs::path(dir) / job;
  if (!fs::is_directory(d, ec)) return files;
  for (const auto& e : fs::directory_iterator(d, ec))
    if (e.is_regular_file() && file_version(e.path()) > 0) files.push_back(e.path());
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return file_version(a) > file_version(b); });
  return files;
}

Result<uint64_t> metadata_u64(const Archive& a, const std::string& key, const std::string& what) {
  auto v = a.get(key, what);
  if (!v.ok()) return v.status();
  char* end = nullptr;
  const uint64_t x = std::strtoull(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0') return corrupt(what + ": metadata " + key + " = '" + *v + "' is not a count");
  return x;
}

// Running means over a telemetry window.
struct Window {
  double critic = 0, actor = 0, q = 0, temperature = 0, lag = 0;
  uint64_t updates = 0, lag_n = 0;
};

}  // namespace

Result<std::string> latest_checkpoint(const std::string& dir, const std::string& job_id) {
  for (const auto& f : checkpoint_files(dir, job_id)) {
    auto bytes = read_file(f.string());
    if (!bytes.ok()) {
      log_line(LogLevel::kWarn, "learner", "skipping checkpoint " + f.string() + ": " + bytes.status().message());
      continue;
    }
    auto a = decode_archive(*bytes, f.string());
    if (!a.ok()) {
      log_line(LogLevel::kWarn, "learner", "skipping checkpoint " + a.status().message());
      continue;
    }
    return f.string();
  }
  return not_found("no valid checkpoint of job '" + job_id + "' in " + dir);
}

Result<LearnerReport> run_learner(Bus& bus, const LearnerOptions& o, ShutdownSignal& shutdown) {
  const std::string who = "learner " + o.job_id;
  auto droq = DroqConfig::from_key_values(o.config);
  if (!droq.ok()) return droq.status();
  PIANOLA_RETURN_IF_ERROR(droq->validate());

  // The clip.
  auto full = music::make_trajectory(o.song);
  if (!full.ok()) return full.status();
  const auto clips = music::split_clips(*full, o.song.song_id);
  if (o.clip_index >= clips.size()) {
    return invalid_argument("song '" + o.song.title + "' has " + std::to_string(clips.size()) + " clips; clip " +
                            std::to_string(o.clip_index) + " does not exist");
  }
  const Clip clip = clips[o.clip_index];
  auto trajectory = std::make_shared<const music::NoteTrajectory>(
      full->slice(static_cast<int>(clip.start_step), static_cast<int>(clip.num_steps)));
  const int obs_dim = kGoalDim + kStateDim;

  DroqAgent agent(*droq, obs_dim, kActionDim, o.seed);
  LearnerReport report;
  uint64_t env_steps_base = 0, version = 0;
  // Resume.
  if (auto path = latest_checkpoint(o.checkpoint_dir, o.job_id); path.ok()) {
    auto bytes = read_file(*path);
    if (!bytes.ok()) return bytes.status();
    auto archive = decode_archive(*bytes, *path);
    if (!archive.ok()) return archive.status();
    PIANOLA_RETURN_IF_ERROR(agent.load_state(*archive).with_context("resuming from " + *path));
    auto steps = metadata_u64(*archive, "env_steps", *path);
    auto ver = metadata_u64(*archive, "version", *path);
    if (!steps.ok()) return steps.status();
    if (!ver.ok()) return ver.status();
    env_steps_base = *steps;
    version = *ver;
    report.resumed = true;
    report.checkpoint_version = version;
    log_line(LogLevel::kInfo, who,
             "resumed from " + *path + " (env steps " + std::to_string(env_steps_base) + ", updates " +
                 std::to_string(agent.updates()) + ")");
  }

  ReplayBuffer replay(droq->replay_capacity, trajectory, kStateDim, kActionDim);
  const int64_t min_size =
      report.resumed ? 4LL * droq->batch_size : std::max<int64_t>(droq->warmup_steps, droq->batch_size);
  SamplesPerInsertLimiter limiter(droq->updates_per_step * droq->batch_size, min_size, 4.0 * droq->batch_size);

  // Announce the job.
  JobSpec spec;
  spec.job_id = o.job_id;
  spec.kind = JobKind::kSpecialist;
  spec.song_spec = o.song;
  spec.clip_spec = clip;
  spec.seed = o.seed;
  spec.config = format_key_values(o.config);
  spec.max_policy_lag = o.max_policy_lag;
  spec.owner = o.learner_id;
  auto job_pub = bus.publisher<JobSpec>(topics::kJobs);
  if (!job_pub.ok()) return job_pub.status();
  PIANOLA_RETURN_IF_ERROR(job_pub->write(spec));

  auto w_pub = bus.publisher<PolicyWeights>(topics::kWeights);
  if (!w_pub.ok()) return w_pub.status();
  auto tel_pub = bus.publisher<LearnerTelemetry>(topics::kLearnerTelemetry);
  if (!tel_pub.ok()) return tel_pub.status();
  auto ckpt_pub = CheckpointPublisher::create(bus, o.learner_id);
  if (!ckpt_pub.ok()) return ckpt_pub.status();

  std::atomic<uint64_t> current_version{version};
  std::atomic<uint64_t> dropped{0};
  std::mutex lag_mu;
  double lag_sum = 0;
  uint64_t lag_n = 0;
  LogRateLimiter drop_log;

  auto publish_weights = [&] {
    PolicyWeights w;
    w.job_id = o.job_id;
    w.version = ++version;
    w.learner_steps = agent.updates();
    w.env_steps = env_steps_base + static_cast<uint64_t>(replay.total_added());
    w.architecture = policy::kArchitecture;
    w.tensors = agent.policy_tensors();
    current_version = version;
    const Status st = w_pub->write(w);
    if (!st.ok()) log_line(LogLevel::kWarn, who, "weights not published: " + st.message());
  };

  // Transitions: only this job's clip, not too stale. Counted when refused, never trained on. The
  // bus has validated every transition of a batch (a malformed one drops the batch, counted there).
  auto refusal = [&](const Transition& t) -> Invalid {
    if (t.clip_index != clip.index)
      return "transition of clip " + std::to_string(t.clip_index) + ", not " + std::to_string(clip.index);
    if (t.policy_version + o.max_policy_lag < current_version.load()) {
      return "stale policy v" + std::to_string(t.policy_version) + " (current v" +
             std::to_string(current_version.load()) + ")";
    }
    return std::nullopt;
  };
  SubscribeOptions<TransitionBatch> t_opts;
  t_opts.want = [&](const TransitionBatch& b) { return b.job_id == o.job_id; };
  auto t_sub = bus.subscribe<TransitionBatch>(
      topics::kTransitions,
      [&](const TransitionBatch& b) {
        for (const Transition& t : b.transitions) {
          Status st = Status::success();
          if (auto why = refusal(t)) st = invalid_argument(*why);
          if (st.ok()) st = replay.add(t);
          if (!st.ok()) {
            ++dropped;
            drop_log.log(LogLevel::kWarn, who, "refused a transition from " + t.actor_id + ": " + st.message());
            continue;
          }
          {
            std::lock_guard lock(lag_mu);
            lag_sum += static_cast<double>(current_version.load() - std::min(current_version.load(), t.policy_version));
            ++lag_n;
          }
          limiter.record_insert();
        }
      },
      t_opts);
  if (!t_sub.ok()) return t_sub.status();

  std::mutex ep_mu;
  SubscribeOptions<EpisodeStats> e_opts;
  e_opts.want = [&](const EpisodeStats& e) { return e.job_id == o.job_id; };
  auto e_sub = bus.subscribe<EpisodeStats>(
      topics::kEpisodes,
      [&](const EpisodeStats& e) {
        std::lock_guard lock(ep_mu);
        if (e.mode == EpisodeMode::kEval) {
          report.last_eval_f1 = e.f1;
          report.best_eval_f1 = std::max(report.best_eval_f1, static_cast<double>(e.f1));
        } else {
          report.last_return = e.episode_return;
        }
      },
      e_opts);
  if (!e_sub.ok()) return e_sub.status();

  auto write_checkpoint = [&]() -> Status {
    Archive a = agent.save_state();
    for (auto& t : agent.policy_tensors()) {
      t.name = "policy/" + t.name;
      a.tensors.push_back(std::move(t));
    }
    for (const auto& [k, v] : o.config) a.metadata[k] = v;
    const uint64_t env_steps = env_steps_base + static_cast<uint64_t>(replay.total_added());
    a.metadata["job_id"] = o.job_id;
    a.metadata["version"] = std::to_string(version);
    a.metadata["learner_steps"] = std::to_string(agent.updates());
    a.metadata["env_steps"] = std::to_string(env_steps);
    a.metadata["song_id"] = o.song.song_id;
    a.metadata["song_title"] = o.song.title;
    a.metadata["clip_index"] = std::to_string(clip.index);
    a.metadata["seed"] = std::to_string(o.seed);
    a.metadata["policy.architecture"] = policy::kArchitecture;
    a.metadata["created_unix_s"] = std::to_string(unix_now());
    const auto bytes = encode_archive(a);
    const std::string path = checkpoint_file_path(o.checkpoint_dir, o.job_id, version);
    const fs::path dir = fs::path(path).parent_path();
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return unavailable("cannot create checkpoint directory " + dir.string() + ": " + ec.message());
    PIANOLA_RETURN_IF_ERROR(write_file_atomic(path, bytes));
    PIANOLA_RETURN_IF_ERROR((*ckpt_pub)->publish(o.job_id, version, agent.updates(), env_steps, bytes));
    report.checkpoint_path = path;
    report.checkpoint_version = version;
    const auto files = checkpoint_files(o.checkpoint_dir, o.job_id);
    for (size_t i = static_cast<size_t>(std::max(1, o.keep_checkpoints)); i < files.size(); ++i)
      fs::remove(files[i], ec);
    return Status::success();
  };

  publish_weights();
  log_line(LogLevel::kInfo, who,
           "training song " + o.song.title + " clip " + std::to_string(clip.index) + " (" +
               std::to_string(trajectory->num_steps()) + " steps), budget " + std::to_string(o.step_budget) +
               " env steps, device " + agent.device());

  std::mt19937_64 rng(o.seed ^ 0x5eedull);
  Batch batch;
  Window win;
  auto tel_time = Clock::now(), ckpt_time = Clock::now(), log_time = Clock::now();
  auto train_start = Clock::now();  // idle time counts from the end of the warm-up
  double blocked_at_train_start = 0;
  double blocked0 = limiter.blocked_seconds();
  uint64_t since_publish = 0, tel_updates = 0;
  bool training_started = false;
  Status failure;
  while (!shutdown.requested() && !(o.stop && o.stop())) {
    const uint64_t env_steps = env_steps_base + static_cast<uint64_t>(replay.total_added());
    bool done = env_steps >= o.step_budget;
    {
      std::lock_guard lock(ep_mu);
      if (o.target_f1 > 0 && report.last_eval_f1 >= o.target_f1) done = report.reached_target = true;
    }
    if (done) break;
    if (limiter.wait_to_sample(droq->batch_size, std::chrono::milliseconds(100))) {
      if (!training_started) {
        training_started = true;
        train_start = Clock::now();
        blocked_at_train_start = limiter.blocked_seconds();
        log_line(LogLevel::kInfo, who, "warm-up done (" + std::to_string(replay.size()) + " transitions), training");
      }
      replay.sample(droq->batch_size, rng, batch);
      const UpdateStats s = agent.update(batch);
      win.critic += s.critic_loss, win.actor += s.actor_loss, win.q += s.q_mean, win.temperature = s.temperature;
      ++win.updates;
      ++tel_updates;
      if (++since_publish >= static_cast<uint64_t>(o.publish_every_updates)) {
        publish_weights();
        since_publish = 0;
      }
    }
    const auto now = Clock::now();
    if (now - tel_time >= std::chrono::seconds(1)) {
      const double dt = std::chrono::duration<double>(now - tel_time).count();
      const double blocked = limiter.blocked_seconds();
      LearnerTelemetry t;
      t.job_id = o.job_id;
      t.learner_id = o.learner_id;
      t.learner_steps = agent.updates();
      t.env_steps = env_steps;
      t.replay_size = static_cast<uint64_t>(replay.size());
      t.updates_per_s = static_cast<float>(static_cast<double>(tel_updates) / dt);
      const double n = std::max<double>(1, static_cast<double>(win.updates));
      t.critic_loss = static_cast<float>(win.critic / n);
      t.actor_loss = static_cast<float>(win.actor / n);
      t.q_mean = static_cast<float>(win.q / n);
      t.temperature = win.temperature;
      {
        std::lock_guard lock(ep_mu);
        t.eval_f1 = static_cast<float>(report.last_eval_f1);
      }
      {
        std::lock_guard lock(lag_mu);
        t.policy_lag = lag_n ? static_cast<float>(lag_sum / static_cast<double>(lag_n)) : 0.0f;
        lag_sum = 0, lag_n = 0;
      }
      t.idle_fraction = training_started ? static_cast<float>(std::min(1.0, (blocked - blocked0) / dt)) : 1.0f;
      t.dropped_samples = dropped.load() + t_sub->stats().invalid.load() + t_sub->stats().rejected.load();
      t.unix_s = unix_now();
      (void)tel_pub->write(t);
      if (o.on_progress) {
        LearnerProgress p;
        p.env_steps = env_steps;
        {
          std::lock_guard lock(ep_mu);
          p.best_eval_f1 = static_cast<float>(std::max(0.0, report.best_eval_f1));
        }
        p.checkpoint_version = report.checkpoint_version;
        o.on_progress(p);
      }
      blocked0 = blocked;
      win = Window{};
      tel_updates = 0;
      tel_time = now;
    }
    if (now - log_time >= std::chrono::seconds(10)) {
      log_line(LogLevel::kInfo, who,
               "env steps " + std::to_string(env_steps) + ", updates " + std::to_string(agent.updates()) +
                   ", weights v" + std::to_string(version));
      log_time = now;
    }
    if (training_started && now - ckpt_time >= std::chrono::duration<double>(o.checkpoint_every_s)) {
      const Status st = write_checkpoint();
      if (!st.ok()) log_line(LogLevel::kWarn, who, "checkpoint failed (training continues): " + st.message());
      ckpt_time = now;
    }
  }
  limiter.close();
  if (since_publish > 0) publish_weights();
  PIANOLA_RETURN_IF_ERROR(write_checkpoint());
  report.env_steps = env_steps_base + static_cast<uint64_t>(replay.total_added());
  report.updates = agent.updates();
  report.version = version;
  report.dropped = dropped.load() + t_sub->stats().invalid.load() + t_sub->stats().rejected.load();
  const double wall = std::chrono::duration<double>(Clock::now() - train_start).count();
  report.idle_fraction =
      training_started && wall > 0 ? std::min(1.0, (limiter.blocked_seconds() - blocked_at_train_start) / wall) : 1.0;
  return report;
}

}  // namespace pianola::learner
