// The RP1M++ recorder (`pianola dataset record DIR`): subscribes to the collectors' LabelledSteps
// on pianola/dagger/steps (every dagger job on the domain; collectors anywhere on the bus need no
// shared disk), assembles each trajectory from its chunks, writes finished trajectories as shard
// files (common/dataset/dataset.h: whole files, written to a temporary and renamed, so a kill -9
// never leaves a partial shard) and then acknowledges them on pianola/dataset/acks, after which
// collectors forget them and the student's learner counts them as safe.
//
// - Layout: DIR/<job_id>/shard-<first trajectory's time, ms>-<recorder>-<n>.h5, one clip's
//   trajectories per file, each file self-describing (song, clip, config, expert) from the job's
//   JobSpec (pianola/jobs, announced by the student's learner) and the chunks' expert fields.
// - Nothing recorded twice: at start the recorder reads the trajectory ids of every shard already
//   in DIR; a trajectory sent again (a collector that missed the ack) is acknowledged, not written.
//   One recorder per DIR (it is the directory's only writer: at start it also removes the hidden
//   temporaries of writes a kill interrupted); several recorders need several directories.
// - A flush writes what is complete every `flush_s` (or at `flush_trajectories` per job); on
//   shutdown it flushes before returning. Partial trajectories of collectors that died mid-episode
//   are dropped after `abandon_s`.
// - Bad input never stops it: a chunk that does not fit its job (sizes, steps past the clip,
//   overlapping steps) is counted and logged; a failed write is logged and retried at the next flush
//   (nothing is acknowledged that is not on disk).
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/bus.h"
#include "common/shutdown.h"
#include "common/status.h"

namespace pianola::dataset {

struct RecorderOptions {
  std::string dir;               // shards go to dir/<job_id>/
  std::string recorder_id;       // e.g. "recorder@host:pid"
  double flush_s = 2.0;          // complete trajectories wait at most this long for the disk
  int flush_trajectories = 16;   // or until this many of one job are complete
  double abandon_s = 600;        // a partial trajectory with no chunk for this long is dropped
  int64_t max_trajectories = 0;  // stop after recording this many (0: until shutdown; for tests)
};

struct RecorderReport {
  uint64_t trajectories = 0;  // written by this run
  uint64_t steps = 0;
  uint64_t shards = 0;      // files written
  uint64_t duplicates = 0;  // complete trajectories already on disk (acknowledged again)
  uint64_t refused = 0;     // chunks that did not fit their job
  uint64_t abandoned = 0;   // partial trajectories dropped
  uint64_t existing = 0;    // trajectories found in DIR at start
};

// Runs until shutdown (or max_trajectories), then flushes. Fails only when DIR cannot be used at
// start (not a directory, unreadable shards are reported and skipped, not fatal).
Result<RecorderReport> run_recorder(Bus& bus, const RecorderOptions& options, ShutdownSignal& shutdown);

}  // namespace pianola::dataset
