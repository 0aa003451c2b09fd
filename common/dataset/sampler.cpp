#include "common/dataset/sampler.h"

#include <algorithm>
#include <cstring>

namespace pianola::dataset {
namespace {

int clamp_step(int t, int steps) { return std::clamp(t, 0, steps - 1); }

Status check_shapes(const std::vector<Shard>& shards) {
  for (const Shard& s : shards) {
    const ShardInfo& a = shards.front().info;
    if (s.info.state_dim != a.state_dim || s.info.action_dim != a.action_dim)
      return invalid_argument("shard " + s.path + " has state/action sizes " + std::to_string(s.info.state_dim) + "/" +
                              std::to_string(s.info.action_dim) + " but " + shards.front().path + " has " +
                              std::to_string(a.state_dim) + "/" + std::to_string(a.action_dim) +
                              "; a sampler reads one hand's data");
  }
  return Status::success();
}

Result<std::vector<music::NoteTrajectory>> all_goals(const std::vector<Shard>& shards) {
  std::vector<music::NoteTrajectory> goals;
  for (const Shard& s : shards) {
    auto g = clip_goals(s.info);
    if (!g.ok()) return g.status().with_context("shard " + s.path);
    goals.push_back(std::move(*g));
  }
  return goals;
}

}  // namespace

Result<music::NoteTrajectory> clip_goals(const ShardInfo& info) {
  music::TrajectoryOptions options;
  options.control_dt = info.control_dt;
  return music::clip_trajectory(info.song, info.clip, options);
}

void observation(const music::NoteTrajectory& goals, const ShardInfo& info, const Trajectory& trajectory, int t,
                 std::span<float> out) {
  const size_t sd = info.state_dim;
  PIANOLA_CHECK(out.size() == music::kGoalDim + sd, "observation: out has the wrong size");
  PIANOLA_CHECK(t >= 0 && t <= trajectory.steps, "observation: t outside 0..steps");
  music::goal_window(goals, music::observation_goal_step(t, trajectory.steps), out.first(music::kGoalDim));
  std::memcpy(out.data() + music::kGoalDim, trajectory.states.data() + static_cast<size_t>(t) * sd, sd * sizeof(float));
}

Result<WindowSampler> WindowSampler::create(std::vector<Shard> shards, const WindowOptions& options) {
  if (options.obs_horizon < 1 || options.pred_horizon < 1)
    return invalid_argument("window horizons must be >= 1 (obs " + std::to_string(options.obs_horizon) +
                            ", prediction " + std::to_string(options.pred_horizon) + ")");
  if (shards.empty()) return invalid_argument("a window sampler needs at least one shard");
  PIANOLA_RETURN_IF_ERROR(check_shapes(shards));
  auto goals = all_goals(shards);
  if (!goals.ok()) return goals.status();
  WindowSampler s;
  s.goals_ = std::move(*goals);
  s.state_dim_ = static_cast<int>(shards.front().info.state_dim);
  s.action_dim_ = static_cast<int>(shards.front().info.action_dim);
  s.obs_horizon_ = options.obs_horizon;
  s.pred_horizon_ = options.pred_horizon;
  s.rng_.seed(options.seed);
  uint64_t total = 0;
  for (uint32_t i = 0; i < shards.size(); ++i) {
    for (uint32_t j = 0; j < shards[i].trajectories.size(); ++j) {
      s.first_step_.push_back(total);
      s.trajectory_.emplace_back(i, j);
      total += static_cast<uint64_t>(shards[i].trajectories[j].steps);
    }
  }
  s.first_step_.push_back(total);
  if (total == 0) return invalid_argument("the shards hold no steps");
  s.shards_ = std::move(shards);
  s.permutation_.resize(total);
  for (uint64_t i = 0; i < total; ++i) s.permutation_[i] = i;
  s.reshuffle();
  return s;
}

void WindowSampler::reshuffle() {
  // Fisher-Yates with rng() % (i + 1): the order depends on the seed alone (std::shuffle's is the
  // library's choice); the modulo bias is below 2^-40 for any dataset that fits in memory.
  for (uint64_t i = permutation_.size() - 1; i > 0; --i) std::swap(permutation_[i], permutation_[rng_() % (i + 1)]);
  cursor_ = 0;
}

StepRef WindowSampler::locate(uint64_t global_step) const {
  const auto it = std::upper_bound(first_step_.begin(), first_step_.end(), global_step) - 1;
  const size_t flat = static_cast<size_t>(it - first_step_.begin());
  return {trajectory_[flat].first, trajectory_[flat].second, static_cast<int>(global_step - *it)};
}

void WindowSampler::window(const StepRef& ref, std::span<float> obs, std::span<float> actions) const {
  const Shard& shard = shards_.at(ref.shard);
  const Trajectory& t = shard.trajectories.at(ref.trajectory);
  const size_t od = static_cast<size_t>(obs_dim()), ad = static_cast<size_t>(action_dim_);
  PIANOLA_CHECK(obs.size() == static_cast<size_t>(obs_horizon_) * od, "window: obs has the wrong size");
  PIANOLA_CHECK(actions.size() == static_cast<size_t>(pred_horizon_) * ad, "window: actions has the wrong size");
  PIANOLA_CHECK(ref.step >= 0 && ref.step < t.steps, "window: step outside the trajectory");
  const int first = ref.step - obs_horizon_ + 1;
  for (int k = 0; k < obs_horizon_; ++k)
    observation(goals_[ref.shard], shard.info, t, clamp_step(first + k, t.steps), obs.subspan(k * od, od));
  for (int k = 0; k < pred_horizon_; ++k) {
    const size_t at = static_cast<size_t>(clamp_step(first + k, t.steps)) * ad;
    std::memcpy(actions.data() + k * ad, t.expert_actions.data() + at, ad * sizeof(float));
  }
}

void WindowSampler::sample(int batch, WindowBatch& out) {
  PIANOLA_CHECK(batch >= 1, "sample: batch must be >= 1");
  const size_t od = static_cast<size_t>(obs_dim()), ad = static_cast<size_t>(action_dim_);
  const size_t obs_row = static_cast<size_t>(obs_horizon_) * od, act_row = static_cast<size_t>(pred_horizon_) * ad;
  out.size = batch;
  out.obs_horizon = obs_horizon_;
  out.pred_horizon = pred_horizon_;
  out.obs_dim = obs_dim();
  out.action_dim = action_dim_;
  out.obs.resize(static_cast<size_t>(batch) * obs_row);
  out.actions.resize(static_cast<size_t>(batch) * act_row);
  out.steps.resize(static_cast<size_t>(batch));
  for (size_t b = 0; b < static_cast<size_t>(batch); ++b) {
    if (cursor_ == permutation_.size()) {
      reshuffle();
      ++epoch_;
    }
    out.steps[b] = locate(permutation_[cursor_++]);
    window(out.steps[b], std::span<float>(out.obs).subspan(b * obs_row, obs_row),
           std::span<float>(out.actions).subspan(b * act_row, act_row));
  }
}

Result<StepIterator> StepIterator::create(const std::vector<Shard>& shards) {
  auto goals = all_goals(shards);
  if (!goals.ok()) return goals.status();
  StepIterator it(shards);
  it.goals_ = std::move(*goals);
  return it;
}

bool StepIterator::next() {
  if (shard_ >= shards_->size()) return false;
  const bool same_trajectory = step_ >= 0 && step_ + 1 < trajectory().steps;
  if (same_trajectory) {
    ++step_;
  } else {
    trajectory_ += step_ >= 0 ? 1 : 0;
    step_ = 0;
    while (shard_ < shards_->size() && trajectory_ >= (*shards_)[shard_].trajectories.size()) {
      ++shard_;
      trajectory_ = 0;
    }
    if (shard_ >= shards_->size()) return false;
  }
  const size_t od = music::kGoalDim + shard().info.state_dim;
  if (same_trajectory) {
    std::swap(obs_, next_obs_);  // the old next observation is this step's
  } else {
    obs_.resize(od);
    observation(goals_[shard_], shard().info, trajectory(), step_, obs_);
  }
  next_obs_.resize(od);
  observation(goals_[shard_], shard().info, trajectory(), step_ + 1, next_obs_);
  return true;
}

}  // namespace pianola::dataset
