// The benchmark's baseline: raw SQLite durable commits/s on the disk of the benchmark's database,
// i.e. what a grant costs when every grant commits alone.
#pragma once

#include <string>

#include "common/status.h"

namespace pianola::scheduler_bench {

// The baseline, measured before and after the fleet sizes (a shared disk's speed drifts during a
// run); ratios use the mean of the two.
struct Baseline {
  double before = 0, after = 0;
  double mean() const { return (before + after) / 2; }
};

// Durable commits/s of raw SQLite on the disk of `path`: WAL, synchronous=FULL, one small UPDATE per
// BEGIN IMMEDIATE..COMMIT, for `seconds`.
Result<double> sqlite_commit_rate(const std::string& path, double seconds);

}  // namespace pianola::scheduler_bench
