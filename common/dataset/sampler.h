// Reading RP1M++ shards as learners and exporters see them: full observations (goal window
// rebuilt + state), windows with observation and prediction horizons, and a sequential walk.
//
// Observation at time index t (0..n) of an n-step trajectory: music::goal_window of the clip at
// music::observation_goal_step(t, n) (kGoalDim = 979 floats), then s_t (state_dim floats): 1144
// floats for Shadow, identical to what the env showed the policy.
//
// Windows (diffusion policy's convention, facts sheet §4; obs horizon To, prediction horizon Tp):
// the window of step t (0 <= t < n) holds the observations t-To+1 .. t and the expert actions
// t-To+1 .. t-To+Tp; indices outside 0 .. n-1 are clamped into it (the edge is replicated). Every
// step of every trajectory is a window, so the first To-1 windows repeat s_0 and the last Tp-To
// repeat the last expert action (diffusion policy's sampler pads 1 step before and 0 after, so it
// never makes those last Tp-To windows; here every step is trained on).
//
// Thread safety: WindowSampler::sample mutates the sampler (its permutation and rng): one sampler
// per thread, or a lock around it; its const methods may run concurrently. StepIterator likewise.
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include "common/dataset/dataset.h"
#include "common/music/trajectory.h"

namespace pianola::dataset {

// The clip's note trajectory (music::clip_trajectory with the shard's control_dt): the goals.
Result<music::NoteTrajectory> clip_goals(const ShardInfo& info);

// Writes the full observation at time index t (0 <= t <= steps) of `trajectory` into `out`
// (exactly kGoalDim + state_dim floats; PIANOLA_CHECK on sizes and t).
void observation(const music::NoteTrajectory& goals, const ShardInfo& info, const Trajectory& trajectory, int t,
                 std::span<float> out);

struct WindowOptions {
  int obs_horizon = 2;   // To >= 1 (OmniPianist: 2)
  int pred_horizon = 4;  // Tp >= 1 (OmniPianist: 4)
  uint64_t seed = 0;     // the std::mt19937_64 that shuffles the steps
};

// Which step a window is anchored at.
struct StepRef {
  uint32_t shard = 0;       // index into the sampler's shards
  uint32_t trajectory = 0;  // index into that shard's trajectories
  int step = 0;             // t
  bool operator==(const StepRef&) const = default;
};

// A batch of windows, row-major.
struct WindowBatch {
  int size = 0, obs_horizon = 0, pred_horizon = 0, obs_dim = 0, action_dim = 0;
  std::vector<float> obs;      // size x To x obs_dim: observations t-To+1 .. t
  std::vector<float> actions;  // size x Tp x action_dim: expert actions t-To+1 .. t-To+Tp
  std::vector<StepRef> steps;  // size: the step t each row is the window of
};

// Windows drawn from every step of every given shard, in a seeded shuffled order: each epoch is
// a fresh uniform permutation of all steps (Fisher-Yates on std::mt19937_64, so the order depends
// on the seed only), so every step is seen once per epoch.
//
// Memory: the shards are held as given (load_shards: about 0.98 KB per Shadow step), plus 8 bytes
// per step for the permutation, 16 per trajectory for the index and one clip's goal steps per
// shard (16 bytes per clip step); observations are assembled per sample, never stored.
class WindowSampler {
 public:
  // Fails (invalid_argument) on bad horizons, no steps, shards of different state or action
  // sizes, or a shard whose clip does not fit its song.
  static Result<WindowSampler> create(std::vector<Shard> shards, const WindowOptions& options);

  // Fills `out` with `batch` (>= 1, PIANOLA_CHECK) windows: the next ones of the permutation,
  // reshuffled when an epoch ends. `out` is resized; reusing one batch avoids reallocation.
  void sample(int batch, WindowBatch& out);

  // The window of one step into `obs` (To x obs_dim) and `actions` (Tp x action_dim).
  void window(const StepRef& ref, std::span<float> obs, std::span<float> actions) const;

  uint64_t num_steps() const { return permutation_.size(); }
  uint64_t epoch() const { return epoch_; }
  int obs_dim() const { return music::kGoalDim + state_dim_; }
  int action_dim() const { return action_dim_; }
  const std::vector<Shard>& shards() const { return shards_; }

 private:
  WindowSampler() = default;
  StepRef locate(uint64_t global_step) const;
  void reshuffle();

  std::vector<Shard> shards_;
  std::vector<music::NoteTrajectory> goals_;               // per shard
  std::vector<uint64_t> first_step_;                       // per trajectory (flat), then the total
  std::vector<std::pair<uint32_t, uint32_t>> trajectory_;  // flat trajectory -> (shard, trajectory)
  std::vector<uint64_t> permutation_;
  uint64_t cursor_ = 0, epoch_ = 0;
  int state_dim_ = 0, action_dim_ = 0, obs_horizon_ = 2, pred_horizon_ = 4;
  std::mt19937_64 rng_;
};

// Every step of every trajectory of the given shards in file order, with its observation and the
// next one (the observation at t + 1; at the last step, s_n with the last step's goal). The
// shards must outlive the iterator.
class StepIterator {
 public:
  static Result<StepIterator> create(const std::vector<Shard>& shards);

  // Moves to the next step (the first on the first call); false when all are visited.
  bool next();
  const Shard& shard() const { return (*shards_)[shard_]; }
  const Trajectory& trajectory() const { return shard().trajectories[trajectory_]; }
  uint32_t shard_index() const { return static_cast<uint32_t>(shard_); }
  uint32_t trajectory_index() const { return static_cast<uint32_t>(trajectory_); }
  int step() const { return step_; }
  std::span<const float> obs() const { return obs_; }
  std::span<const float> next_obs() const { return next_obs_; }

 private:
  explicit StepIterator(const std::vector<Shard>& shards) : shards_(&shards) {}
  const std::vector<Shard>* shards_;
  std::vector<music::NoteTrajectory> goals_;
  size_t shard_ = 0, trajectory_ = 0;
  int step_ = -1;
  std::vector<float> obs_, next_obs_;
};

}  // namespace pianola::dataset
