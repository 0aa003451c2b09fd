// The replay buffer of one specialist job: compact transitions (the 165-float state, not the 1144
// observation) in a fixed-capacity ring, with goal windows rebuilt at sampling time from the clip's
// note trajectory and each transition's time index. Thread-safe (one mutex): actors' transitions
// are added from DDS callbacks while the learner thread samples.
//
// Memory: the ring reserves capacity x (2 x state_dim + act_dim + 1) floats up front but touches
// (and so makes resident) only what has been filled. The goal windows are not stored per
// transition: the clip's goal rows are kept once, padded with kLookahead zero rows, so the window
// at step t is the contiguous slice of rows t..t+10 (identical to music::goal_window).
//
// Saved and loaded as one file (save/load), so that a resumed learner does not start cold. Layout,
// little-endian, format 1 (kReplayHeaderBytes = 104 bytes of header, then the filled part only):
//   0 magic "PNLRPLY1"          8 u32 format version (1)   12 u32 state_dim   16 u32 act_dim
//  20 u32 clip steps           24 i64 capacity            32 i64 size        40 i64 next index
//  48 i64 total_added          56 u64 clip fingerprint (the first 8 bytes of the SHA-256 of the
//     clip's goal rows)        64 u64 payload bytes       72 32 bytes SHA-256 of bytes 0..71 and
//     the payload
// payload: states f32[size x state_dim], next states f32[size x state_dim], actions
// f32[size x act_dim], rewards f32[size], steps u32[size], terminal u8[size]; ring slot i is row i,
// so a loaded buffer samples exactly as the saved one with the same rng.
// Size on disk: 104 + size x (4 x (2 x state_dim + act_dim + 2) + 1) bytes, 1485 bytes per
// transition for the reference task (148.5 MB for 100k, 1.49 GB for the default 1M capacity).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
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

  // Writes the buffer to `path` atomically (write_file_atomic: temporary, fsync, rename). The ring
  // is copied into one file-sized byte buffer (allocated and touched before the mutex is taken:
  // adds wait only for the copy, about 20 ms per 100k transitions), then hashed and written outside
  // the mutex; the peak extra memory is the file's size. 100k reference transitions (148.5 MB) took
  // 1.2-1.6 s to save and 0.9 s to load on a loaded 2-core VM (page cache, ext4). Errors name the
  // path (write_file_atomic's).
  Status save(const std::string& path) const;
  // Replaces the contents with those of a file written by save() for the same job: the same
  // state_dim, act_dim, capacity and clip (steps and goal fingerprint). Everything is checked
  // before anything is replaced, so on any error the buffer is unchanged. Errors name the path and
  // the byte offset or field: not_found (no file), invalid_argument (a valid file of another
  // job's shape: dims, capacity, clip), corrupt (truncated, trailing bytes, bad magic or format,
  // inconsistent counters, hash mismatch, a step index past the clip).
  Status load(const std::string& path);

  int obs_dim() const { return music::kGoalDim + state_dim_; }
  int state_dim() const { return state_dim_; }
  int act_dim() const { return act_dim_; }
  int64_t capacity() const { return capacity_; }

 private:
  struct Item;
  uint64_t clip_fingerprint() const;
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
