// What a dataset holds, for `pianola dataset inspect` and for people deciding what to train on.
//
// Thread safety: pure functions over files and values.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/status.h"

namespace pianola::dataset {

// A distribution of F1 values in [0, 1].
struct F1Distribution {
  uint64_t count = 0;
  double min = 0, median = 0, mean = 0, max = 0;  // 0 when count is 0
  double above_075 = 0, above_05 = 0;             // share of values > 0.75 and > 0.5 (the paper's landmarks)
};

// One clip of the dataset (all its shards together).
struct ClipSummary {
  std::string song_id, title;
  uint32_t clip_index = 0;
  uint64_t shards = 0, trajectories = 0, steps = 0;
  std::string expert_job_id;  // of the clip's first shard
  float expert_f1 = 0;
};

struct DatasetSummary {
  uint64_t shards = 0, trajectories = 0, steps = 0;
  uint64_t bytes = 0;       // the shard files' sizes on disk
  uint64_t duplicates = 0;  // trajectories whose (clip, id) an earlier shard already held: not counted
  uint64_t songs = 0, clips = 0;
  uint64_t expert_trajectories = 0, terminal = 0;
  F1Distribution f1;                    // per trajectory
  F1Distribution expert_f1;             // per clip
  std::map<uint32_t, uint64_t> rounds;  // round -> trajectories
  std::vector<ClipSummary> clips_list;  // sorted by song id, then clip index
};

// Reads every shard under `paths` (list_shards of each; every shard fully read and verified, one at
// a time, so memory is one shard) and summarises. Fails on the first unreadable shard, naming it,
// and (not_found) when a path holds no shards.
Result<DatasetSummary> summarize(const std::vector<std::string>& paths);

// The summary as one JSON object (keys as the struct's fields; "clips_list" as "per_clip").
std::string summary_json(const DatasetSummary& summary);
// The summary for people, a few lines (per-clip lines up to `max_clips`).
std::string summary_text(const DatasetSummary& summary, size_t max_clips = 20);

}  // namespace pianola::dataset
