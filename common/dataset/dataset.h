// The RP1M++ dataset format: what a DAgger collection stores per clip, in HDF5 shards.
//
// A dataset is a directory of shard files (`*.h5`, any depth). One shard holds finished trajectories
// of one clip, collected by one dagger job and labelled by one expert; a clip's data may be several
// shards (the recorder writes one per flush; merge_shards compacts them). The 979-float goal window
// is not stored: it is rebuilt from the song and clip stored in the shard (music::goal_window at
// music::observation_goal_step), exactly as the replay buffer and the wire transitions do, so a step
// costs the non-goal state, two actions and two floats.
//
// File layout, schema version 1 (every dataset chunked along time, shuffle + deflate + Fletcher32
// per chunk, little-endian IEEE/standard types, HDF5 1.8 file format so that any HDF5 from 1.8 on
// reads it and object headers carry checksums; h5py or h5dump read it without pianola):
//   / attributes      format "pianola-rp1m++", schema_version u32, pianola_version (the build that
//                     wrote the file), job_id, hand, expert_job_id, expert_sha256 (strings),
//                     control_dt f64, state_dim u32, action_dim u32, expert_version u64,
//                     expert_f1 f32, clip_song_id, clip_index u32, clip_start_step u32,
//                     clip_num_steps u32, num_trajectories u64, num_steps u64
//   /song             attributes song_id, title, source (strings), stretch f64; datasets
//                     note_pitch u8[K], note_velocity u8[K], note_onset_s f64[K], note_offset_s
//                     f64[K], sustain_time_s f64[S], sustain_value u8[S] (the Song of
//                     common/messages.h field for field, doubles bit-exact)
//   /config           string[C, 2]: every config value of the job, (key, value) rows sorted by key
//   /steps            N = sum of steps over trajectories; rows are time-major and trajectories
//                     concatenated in order (trajectory i owns rows start[i] .. start[i]+steps[i]-1):
//                     state f32[N, state_dim] (s_t), expert_action f32[N, action_dim] (the label
//                     at s_t), action f32[N, action_dim] (executed), reward f32[N], f1 f32[N]
//   /trajectories     T rows: id string[T], seed u64, round u32, expert_acted u8, policy_version
//                     u64, start i64 (first row in /steps), steps u32, terminal u8, return f64,
//                     f1 f32, final_state f32[T, state_dim] (s_n, the state after the last step)
// Strings are fixed-length, NUL-padded, as long as the longest value (h5py reads them as bytes).
// Chunks hold kChunkRows rows (fewer when the dataset is smaller); the figures behind the choice
// are in README.md ("Dataset (RP1M++)").
//
// Why not JSON for the song: a title is a file stem and may not be UTF-8 (a JSON parser refuses
// it), binary doubles round-trip exactly, and the reader needs no parser.
//
// Crash safety: a shard is written whole to a hidden temporary (".NAME.XXXXXX.tmp") in the target
// directory, closed, fsynced with its directory and renamed onto the name: a kill -9 at any moment
// leaves no file or a complete one. Readers skip hidden files. There are no appends: the recorder
// writes a new shard per flush.
//
// Errors: every function returns a Status naming the file, the HDF5 object or field and what to do;
// HDF5's own error printing is turned off for the calling thread, and its innermost message is
// quoted. Codes: not_found (no such file), corrupt (truncated, damaged, checksum, inconsistent
// offsets or lengths, non-finite values, a file that is not a pianola shard), invalid_argument (a
// shard of another schema version, invalid values given to the writer, shards that cannot merge),
// internal (the file system).
//
// Thread safety: every function is reentrant (the Debian build of HDF5 is thread-safe and
// serialises its calls internally); values are plain and owned by the caller.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola::dataset {

inline constexpr const char* kFormat = "pianola-rp1m++";
inline constexpr uint32_t kSchemaVersion = 1;
// Rows per HDF5 chunk of every dataset and the deflate level (after the byte shuffle). 1024 rows:
// a /steps/state chunk (676 KB for Shadow) fits HDF5's default 1 MiB chunk cache, so a reader that
// slices windows (h5py) decompresses each chunk once; 4096 rows saved 0.6 % of the bytes. Level 1:
// 2 % more bytes than level 4 at 1.2-1.3x its write rate (README.md, "Dataset (RP1M++)").
inline constexpr int kChunkRows = 1024;
inline constexpr int kDeflateLevel = 1;
// Longest trajectory id, config key or value, and info string, in bytes.
inline constexpr size_t kMaxStringBytes = 4096;

// What one shard file says about all of its trajectories.
struct ShardInfo {
  Song song;                  // the whole song (common/messages.h): enough to rebuild the goals
  Clip clip;                  // which clip of the song (song_id, index, start_step, num_steps)
  double control_dt = 0.05;   // s per control step
  std::string job_id;         // the dagger job that collected it
  std::string hand;           // the hand registry's name, e.g. "shadow_e3m5"
  uint32_t state_dim = 0;     // non-goal state floats (165 for Shadow)
  uint32_t action_dim = 0;    // action floats (39 for Shadow)
  std::string expert_job_id;  // the specialist whose policy labelled the steps
  std::string expert_sha256;  // hex SHA-256 of the expert checkpoint
  uint64_t expert_version = 0;
  float expert_f1 = 0;                                      // the expert's F1 on this clip, [0, 1]
  std::vector<std::pair<std::string, std::string>> config;  // every config value of the job, sorted by key
  std::string pianola_version;  // the build that wrote the file: set by the writer (a caller's value is ignored)
  uint32_t schema_version = kSchemaVersion;  // filled by the reader

  bool operator==(const ShardInfo&) const = default;
};

// One episode of the clip; it always starts at clip step 0.
struct Trajectory {
  std::string id;                     // unique key within a dataset (e.g. "<job>/<collector>/<seq>"), no NUL
  uint64_t seed = 0;                  // the episode's seed
  uint32_t round = 0;                 // 0: expert warm-up; k >= 1: the k-th student policy
  bool expert_acted = false;          // true exactly when round == 0: the expert executed the actions
  uint64_t policy_version = 0;        // version of the acting student's weights (0 for the expert)
  int steps = 0;                      // n, 1 <= n <= clip.num_steps
  std::vector<float> states;          // (n + 1) x state_dim: s_0 .. s_n (s_n = state after the last step)
  std::vector<float> expert_actions;  // n x action_dim: the expert's (mean) action at s_t: the label
  std::vector<float> actions;         // n x action_dim: what was executed, in [-1, 1]
  std::vector<float> rewards;         // n: env reward of the executed action
  std::vector<float> step_f1;         // n: key-press F1 of step t, [0, 1] (common metrics convention)
  bool terminal = false;              // the last step ended in failure (else time limit / stopped)
  double episode_return = 0;          // sum of rewards (checked to 1e-3 relative)
  float f1 = 0;                       // episode mean key-press F1, [0, 1]

  bool operator==(const Trajectory&) const = default;
};

// A shard file read back: its info and its trajectories, in file order.
struct Shard {
  std::string path;
  ShardInfo info;
  std::vector<Trajectory> trajectories;
};

// The version this build writes into pianola_version (CMake's PROJECT_VERSION).
const char* build_version();

// Checks a shard's info on its own: non-empty job_id, hand and clip; the clip names the song and
// fits it (music::clip_trajectory with control_dt succeeds); control_dt finite and > 0; dims in
// 1..kMaxStateDim / kMaxActionDim; expert_f1 in [0, 1]; config keys sorted and unique; strings
// without NUL and at most kMaxStringBytes. invalid_argument saying which field and why.
Status validate_info(const ShardInfo& info);

// Checks one trajectory against its shard's info: id (non-empty, no NUL, at most kMaxStringBytes),
// 1 <= steps <= clip.num_steps, every vector's size, every value finite, actions and expert actions
// in [-1, 1], step_f1 and f1 in [0, 1], expert_acted == (round == 0), policy_version 0 when the
// expert acted, episode_return equal to the sum of rewards (to 1e-3 relative). invalid_argument
// naming the trajectory, the field and the index. Used by the writer and the reader.
Status validate(const ShardInfo& info, const Trajectory& trajectory);

// Writes `trajectories` (at least one, unique ids) as the shard at `path`, atomically (see the
// header comment). Everything is validated first: on any error nothing is written and no
// temporary is left. Overwrites an existing file. Peak extra memory: one column of the shard.
Status write_shard(const std::string& path, const ShardInfo& info, const std::vector<Trajectory>& trajectories);

// Reads and verifies the whole shard at `path`: the format name, the schema version (another one
// is an invalid_argument naming the version found and kSchemaVersion), the info (validate_info),
// every dataset's type, rank and length, offsets contiguous (start[0] == 0, start[i+1] ==
// start[i] + steps[i], the last end == the rows of /steps), every trajectory (validate), duplicate
// ids, and every chunk's Fletcher32 checksum.
Result<Shard> read_shard(const std::string& path);

// Compacts shards of one clip into `output` (atomic, as write_shard): the inputs must share the
// clip, the song and the job info (everything but pianola_version). Trajectories are kept in input
// order; a duplicate id with the same content is dropped, one with other content is an error
// naming both files. `output` may be one of the inputs.
Status merge_shards(const std::vector<std::string>& inputs, const std::string& output);

// The shards at `path`: {path} for a file; for a directory every "*.h5" below it, recursively,
// sorted, skipping hidden files and directories (names starting with '.', e.g. a writer's
// temporaries). A directory with no shards gives an empty list. not_found if `path` does not exist.
Result<std::vector<std::string>> list_shards(const std::string& path);
// list_shards of every path, in order; a path with no shards is not_found naming it.
Result<std::vector<std::string>> list_shards(const std::vector<std::string>& paths);

// The shards of list_shards(path) for each path, read (read_shard) one by one; a trajectory whose
// id was already seen in an earlier shard of the same clip is dropped and counted in
// `*duplicates` (when given). The whole dataset is in memory: about 4 x (state_dim + 2 x
// action_dim + 2) bytes per step plus one state per trajectory (0.98 KB per step for Shadow).
Result<std::vector<Shard>> load_shards(const std::vector<std::string>& paths, uint64_t* duplicates = nullptr);

}  // namespace pianola::dataset
