#include "common/dataset/recorder.h"

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/dataset/dataset.h"
#include "common/dds/topics.h"
#include "common/log.h"
#include "common/process.h"
#include "common/text.h"

namespace pianola::dataset {
namespace {

using Clock = std::chrono::steady_clock;

// "a/b c" -> "a_b_c": a job id as one path component.
std::string path_component(const std::string& id) {
  std::string out = id;
  for (char& ch : out)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '.' || ch == '-' || ch == '_')) ch = '_';
  if (out.empty() || out[0] == '.') out.insert(out.begin(), '_');
  return out;
}

// A trajectory whose chunks are still arriving, keyed by first step (a resent chunk replaces its twin).
struct Partial {
  std::map<uint32_t, LabelledSteps> chunks;
  Clock::time_point last_seen;
};

// One dagger job's recording state.
struct JobState {
  std::optional<JobSpec> spec;              // from pianola/jobs
  std::map<std::string, Partial> partial;   // by trajectory id
  std::vector<Trajectory> complete;         // assembled, waiting for the disk
  LabelledSteps expert;                     // the newest last chunk: its expert fields
  Clock::time_point first_complete;         // when the oldest of `complete` was assembled
  std::set<std::string> recorded, pending;  // on disk; assembled and not yet on disk
  std::vector<std::string> reacks;          // duplicates to acknowledge again
  uint64_t recorded_steps = 0;
  uint64_t shards = 0;
};

class Recorder {
 public:
  Recorder(Bus& bus, const RecorderOptions& o, ShutdownSignal& shutdown)
      : bus_(bus), o_(o), shutdown_(shutdown), who_("recorder " + o.recorder_id) {}
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  Result<RecorderReport> run();

 private:
  Status scan_existing();
  void remove_stale_temporaries();
  Status open_endpoints();
  void on_chunk(const LabelledSteps& c);
  void on_job(const JobSpec& j);
  bool complete_locked(JobState& job, const std::string& id, Partial& p);
  void flush(bool all);
  Status write_job(const std::string& job_id, JobState& job);
  void acknowledge(const std::string& job_id, const JobState& job, std::vector<std::string> ids);
  void drop_abandoned_locked(Clock::time_point now);
  bool done() const;

  Bus& bus_;
  const RecorderOptions& o_;
  ShutdownSignal& shutdown_;
  const std::string who_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, JobState> jobs_;
  RecorderReport report_;
  LogRateLimiter refused_log_;

  Publisher<DatasetAck> ack_pub_;
  Subscription steps_sub_, jobs_sub_;  // last: their callbacks use the members above
};

Result<RecorderReport> Recorder::run() {
  PIANOLA_RETURN_IF_ERROR(scan_existing());
  PIANOLA_RETURN_IF_ERROR(open_endpoints());
  log_line(LogLevel::kInfo, who_,
           "recording dagger trajectories to " + o_.dir + " (" + std::to_string(report_.existing) + " already there)");
  while (!shutdown_.requested() && !done()) {
    {
      std::unique_lock lock(mu_);
      cv_.wait_for(lock, std::chrono::duration<double>(std::min(0.25, o_.flush_s)));
    }
    flush(false);
  }
  flush(true);
  std::lock_guard lock(mu_);
  return report_;
}

bool Recorder::done() const {
  std::lock_guard lock(mu_);
  return o_.max_trajectories > 0 && static_cast<int64_t>(report_.trajectories) >= o_.max_trajectories;
}

// A shard write killed before its rename leaves its hidden temporary (".NAME.XXXXXX.tmp"); readers
// skip them, and this recorder, the directory's only writer, removes them at start.
void Recorder::remove_stale_temporaries() {
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(o_.dir, ec);
       !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (!it->is_regular_file(ec) || name.size() < 5 || name[0] != '.' || !name.ends_with(".tmp")) continue;
    std::error_code rm;
    if (std::filesystem::remove(it->path(), rm))
      log_line(LogLevel::kInfo, who_, "removed the temporary of an interrupted write: " + it->path().string());
  }
}

// The ids already in DIR, per job: never written again. Unreadable shards are named and skipped.
Status Recorder::scan_existing() {
  std::error_code ec;
  std::filesystem::create_directories(o_.dir, ec);
  if (ec || !std::filesystem::is_directory(o_.dir))
    return invalid_argument("dataset directory " + o_.dir + " cannot be created or is not a directory" +
                            (ec ? ": " + ec.message() : ""));
  remove_stale_temporaries();
  auto files = list_shards(o_.dir);
  if (!files.ok()) return files.status();
  for (const std::string& f : *files) {
    auto shard = read_shard(f);
    if (!shard.ok()) {
      log_line(LogLevel::kWarn, who_, "skipping an unreadable shard: " + shard.status().message());
      continue;
    }
    JobState& job = jobs_[shard->info.job_id];
    ++job.shards;
    for (const Trajectory& t : shard->trajectories) {
      if (!job.recorded.insert(t.id).second) continue;
      job.recorded_steps += static_cast<uint64_t>(t.steps);
      ++report_.existing;
    }
  }
  return Status::success();
}

Status Recorder::open_endpoints() {
  auto acks = bus_.publisher<DatasetAck>(topics::kDatasetAcks);
  if (!acks.ok()) return acks.status();
  ack_pub_ = std::move(acks).value();
  SubscribeOptions<JobSpec> j_opts;
  j_opts.want = [](const JobSpec& j) { return j.kind == JobKind::kDagger; };
  auto jobs = bus_.subscribe<JobSpec>(
      topics::kJobs, [this](const JobSpec& j) { on_job(j); }, j_opts);
  if (!jobs.ok()) return jobs.status();
  jobs_sub_ = std::move(jobs).value();
  auto steps = bus_.subscribe<LabelledSteps>(topics::kLabelledSteps, [this](const LabelledSteps& c) { on_chunk(c); });
  if (!steps.ok()) return steps.status();
  steps_sub_ = std::move(steps).value();
  return Status::success();
}

void Recorder::on_job(const JobSpec& j) {
  std::lock_guard lock(mu_);
  jobs_[j.job_id].spec = j;
  cv_.notify_all();
}

void Recorder::on_chunk(const LabelledSteps& c) {
  std::lock_guard lock(mu_);
  JobState& job = jobs_[c.job_id];
  if (job.recorded.contains(c.trajectory_id) || job.pending.contains(c.trajectory_id)) {
    if (c.last && job.recorded.contains(c.trajectory_id)) {
      job.reacks.push_back(c.trajectory_id);
      ++report_.duplicates;
      cv_.notify_all();
    }
    return;
  }
  Partial& p = job.partial[c.trajectory_id];
  p.chunks[c.first_step] = c;
  p.last_seen = Clock::now();
  if (complete_locked(job, c.trajectory_id, p)) {
    job.partial.erase(c.trajectory_id);
    cv_.notify_all();
  }
}

// Assembles the trajectory when its chunks cover steps 0..total without gaps; true when it did
// (or refused it as malformed).
bool Recorder::complete_locked(JobState& job, const std::string& id, Partial& p) {
  const LabelledSteps& last = std::prev(p.chunks.end())->second;
  if (!last.last) return false;
  uint32_t next = 0;
  for (const auto& [first, c] : p.chunks) {
    if (first != next) return false;  // a gap (or an overlap): wait for the missing chunk
    next = first + c.num_steps;
  }
  Trajectory t;
  t.id = id;
  t.seed = last.seed;
  t.round = last.round;
  t.expert_acted = last.expert_acted;
  t.policy_version = last.policy_version;
  t.steps = static_cast<int>(last.total_steps);
  t.terminal = last.terminal;
  t.episode_return = last.episode_return;
  t.f1 = last.f1;
  size_t state_dim = 0;
  for (const auto& [first, c] : p.chunks) {
    state_dim = c.states.size() / (c.num_steps + 1);
    t.states.insert(t.states.end(), c.states.begin(), c.states.end() - static_cast<std::ptrdiff_t>(state_dim));
    t.expert_actions.insert(t.expert_actions.end(), c.expert_actions.begin(), c.expert_actions.end());
    t.actions.insert(t.actions.end(), c.actions.begin(), c.actions.end());
    t.rewards.insert(t.rewards.end(), c.rewards.begin(), c.rewards.end());
    t.step_f1.insert(t.step_f1.end(), c.step_f1.begin(), c.step_f1.end());
  }
  t.states.insert(t.states.end(), last.states.end() - static_cast<std::ptrdiff_t>(state_dim), last.states.end());
  job.expert = last;
  if (job.complete.empty()) job.first_complete = Clock::now();
  job.complete.push_back(std::move(t));
  job.pending.insert(id);
  return true;
}

// Writes each job's complete trajectories when enough are waiting or the oldest waited flush_s
// (all: whatever is complete), then acknowledges them; re-acknowledges duplicates.
void Recorder::flush(bool all) {
  std::unique_lock lock(mu_);
  const auto now = Clock::now();
  drop_abandoned_locked(now);
  for (auto& [job_id, job] : jobs_) {
    if (!job.reacks.empty()) acknowledge(job_id, job, std::exchange(job.reacks, {}));
    if (job.complete.empty() || !job.spec) continue;
    const bool due = all || static_cast<int>(job.complete.size()) >= o_.flush_trajectories ||
                     now - job.first_complete >= std::chrono::duration<double>(o_.flush_s);
    if (!due) continue;
    if (const Status st = write_job(job_id, job); !st.ok())
      log_line(LogLevel::kWarn, who_,
               "shard of " + job_id + " not written (retrying at the next flush): " + st.message());
  }
}

// One shard file of the job's complete trajectories, then their acknowledgement. Under mu_ (the
// write is the recorder's only work; chunks queue in the bus meanwhile).
Status Recorder::write_job(const std::string& job_id, JobState& job) {
  const JobSpec& spec = *job.spec;
  ShardInfo info;
  info.song = spec.song_spec;
  info.clip = spec.clip_spec;
  info.job_id = job_id;
  info.state_dim = spec.state_dim;
  info.action_dim = spec.action_dim;
  info.expert_job_id = job.expert.expert_job;
  info.expert_sha256 = job.expert.expert_sha256;
  info.expert_version = job.expert.expert_version;
  info.expert_f1 = job.expert.expert_f1;
  auto kv = parse_key_values(spec.config, "the config of job '" + job_id + "'");
  if (!kv.ok()) return kv.status();
  info.hand = kv->contains("scene.hand") ? kv->at("scene.hand") : "shadow_e3m5";
  for (const auto& [k, v] : *kv) info.config.emplace_back(k, v);
  std::erase_if(job.complete, [&](const Trajectory& t) {
    const Status st = validate(info, t);
    if (st.ok()) return false;
    ++report_.refused;
    job.pending.erase(t.id);
    refused_log_.log(LogLevel::kWarn, who_, "refused trajectory " + t.id + " of " + job_id + ": " + st.message());
    return true;
  });
  if (job.complete.empty()) return Status::success();
  const std::string dir = o_.dir + "/" + path_component(job_id);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return invalid_argument("cannot create " + dir + ": " + ec.message());
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count();
  const std::string path = dir + "/shard-" + std::to_string(ms) + "-" + path_component(o_.recorder_id) + "-" +
                           std::to_string(job.shards) + ".h5";
  PIANOLA_RETURN_IF_ERROR(write_shard(path, info, job.complete));
  std::vector<std::string> ids;
  uint64_t steps = 0;
  for (const Trajectory& t : job.complete) {
    ids.push_back(t.id);
    steps += static_cast<uint64_t>(t.steps);
    job.recorded.insert(t.id);
    job.pending.erase(t.id);
  }
  job.recorded_steps += steps;
  ++job.shards;
  report_.trajectories += ids.size();
  report_.steps += steps;
  ++report_.shards;
  log_line(LogLevel::kInfo, who_,
           "wrote " + std::to_string(ids.size()) + " trajectories (" + std::to_string(steps) + " steps) to " + path +
               "; " + std::to_string(job.recorded.size()) + " recorded for " + job_id);
  job.complete.clear();
  acknowledge(job_id, job, std::move(ids));
  return Status::success();
}

void Recorder::acknowledge(const std::string& job_id, const JobState& job, std::vector<std::string> ids) {
  DatasetAck a;
  a.job_id = job_id;
  a.recorder_id = o_.recorder_id;
  a.trajectory_ids = std::move(ids);
  a.trajectories = job.recorded.size();
  a.steps = job.recorded_steps;
  a.unix_s = unix_now();
  if (const Status st = ack_pub_.write(a); !st.ok())
    log_line(LogLevel::kWarn, who_, "acknowledgement for " + job_id + " not sent (collectors resend): " + st.message());
}

void Recorder::drop_abandoned_locked(Clock::time_point now) {
  for (auto& [job_id, job] : jobs_) {
    for (auto it = job.partial.begin(); it != job.partial.end();) {
      if (now - it->second.last_seen < std::chrono::duration<double>(o_.abandon_s)) {
        ++it;
        continue;
      }
      log_line(LogLevel::kInfo, who_, "dropping the incomplete trajectory " + it->first + " of " + job_id);
      ++report_.abandoned;
      it = job.partial.erase(it);
    }
  }
}

}  // namespace

Result<RecorderReport> run_recorder(Bus& bus, const RecorderOptions& options, ShutdownSignal& shutdown) {
  Recorder recorder(bus, options, shutdown);
  return recorder.run();
}

}  // namespace pianola::dataset
