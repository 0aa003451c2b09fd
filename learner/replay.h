// The replay buffer of one specialist job: compact transitions (the 165-float state, not the 1144
// observation) in a fixed-capacity ring, with goal windows rebuilt at sampling time from the clip's
// note trajectory and each transition's time index. Thread-safe (one mutex): actors' transitions
// are added from DDS callbacks while the learner thread samples.
//
// Memory: the ring reserves capacity x (2 x state_dim + act_dim + 1) floats up front but touches
// (and so makes resident) only what has been filled. The goal windows are not stored per
// transition: the clip's goal rows are kept once, padded with kLookahead zero rows, so the window
// at step t is the contiguous slice of rows t..t+10 (identical to music::goal_window).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <vector>

#include "common/messages.h"
#include "common/music/trajectory.h"
#include "common/status.h"

namespace pianola::learner {

// A training batch, row-major float arrays.
struct Batch {
  int size = 0;
  int obs_dim = 0, act_dim = 0;
  std::vector<float> obs;       // size x obs_dim (goal window + state)
  std::vector<float> action;    // size x act_dim
  std::vector<float> reward;    // size
  std::vector<float> next_obs;  // size x obs_dim
  std::vector<float> not_done;  // size: 0 after a terminal (failure) step, else 1 (time limits bootstrap)
};

class ReplayBuffer {
 public:
  // `trajectory` is the clip's (at least one step); state_dim 165 and act_dim 39 for the reference
  // task; capacity >= 1 (PIANOLA_CHECK on all three).
  ReplayBuffer(int64_t capacity, std::shared_ptr<const music::NoteTrajectory> trajectory, int state_dim, int act_dim);

  // Checks sizes and the step index against the clip; invalid transitions are refused with a
  // Status saying what is wrong (the caller counts them).
  Status add(const Transition& t);
  int64_t size() const;
  int64_t total_added() const;
  // Uniform with replacement (indices from `rng`, so a seeded rng gives the same batch). Requires
  // size() > 0 and batch_size > 0. `out` is resized; reusing one Batch avoids reallocation.
  void sample(int batch_size, std::mt19937_64& rng, Batch& out) const;

  int obs_dim() const { return music::kGoalDim + state_dim_; }
  int state_dim() const { return state_dim_; }
  int act_dim() const { return act_dim_; }
  int64_t capacity() const { return capacity_; }

 private:
  struct Item;
  const int64_t capacity_;
  std::shared_ptr<const music::NoteTrajectory> trajectory_;
  const int state_dim_, act_dim_;
  mutable std::mutex mu_;
  std::vector<float> states_, next_states_, actions_, rewards_;
  std::vector<uint32_t> steps_;
  std::vector<uint8_t> terminal_;
  // (num_steps + kLookahead) x kGoalRowDim: the trajectory's goal rows, then zero rows.
  std::vector<float> goal_rows_;
  int64_t next_ = 0, size_ = 0, added_ = 0;
};

}  // namespace pianola::learner
