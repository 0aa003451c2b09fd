// RP1M++ shards -> one HDF5 file in robomimic's layout, readable without pianola (h5py, robomimic's
// loaders, anything that reads HDF5): full observations with the goal rebuilt.
//
// Layout (facts sheet §10; `--obs-layout full`: the observation as one dataset, not per-key groups):
//   /data               attributes total (u64: steps in all demos), env_args (JSON text:
//                       env_name "pianola-rp1m++", type "pianola", env_kwargs {hand, control_dt,
//                       state_dim, action_dim, obs_dim, goal_dim}, pianola_version, and "clips": one
//                       entry per clip {song {song_id, title, source, stretch}, clip {index,
//                       start_step, num_steps}, job_id, expert {job_id, sha256, version, f1}})
//   /data/demo_N        N = 0, 1, ... in shard order then trajectory order; attributes num_samples
//                       (n), id, song_id, clip_index, seed, round, expert_acted, policy_version,
//                       terminal, return, f1, shard (the file it came from); datasets
//                       obs f32[n, obs_dim] (observation at t), next_obs f32[n, obs_dim] (at t + 1),
//                       actions f32[n, action_dim] (the expert's labels: what to imitate),
//                       executed_actions f32[n, action_dim], rewards f32[n], dones u8[n] (1 at the
//                       last step, whether the episode failed or ran out of time: see `terminal`)
// Datasets are chunked, shuffled and deflated (h5py decompresses them transparently).
//
// A trajectory whose (clip, id) an earlier shard already held is skipped (load_shards).
// Memory: one input path's shards (load_shards) plus one demo's observations at a time.
// Written atomically like a shard (hidden temporary, fsync, rename).
#pragma once

#include <string>
#include <vector>

#include "common/status.h"

namespace pianola::dataset {

struct ExportReport {
  uint64_t demos = 0, steps = 0, duplicates = 0;
};

// Exports every shard under `inputs` (files or directories) into `output`. The inputs must share
// the hand (state and action sizes). Errors name the shard or the output file.
Result<ExportReport> export_robomimic(const std::vector<std::string>& inputs, const std::string& output);

}  // namespace pianola::dataset
