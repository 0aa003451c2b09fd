// Synthetic but realistic RP1M++ data for the dataset benchmark. The floor rule keeps MuJoCo out of
// common/, so nothing here steps the env; the values are drawn to look like a Shadow rollout where it
// matters for compression: the 88 key joints are 0 except for short presses (a few steps rising to
// the 4-degree travel), the sustain state is 0/1, fingertips (30) and hand joints (46) are smooth
// random walks (velocity-damped), actions are smooth AR(1) processes in [-1, 1], the expert's
// labels are the executed actions plus a small disagreement (equal on warm-up rounds), rewards and
// per-step F1 are continuous with runs of exact 1.
#pragma once

#include <cstdint>
#include <vector>

#include "common/dataset/dataset.h"

namespace pianola::dataset {

// A generated song (a melody and chords for `steps` control steps at stretch 1.25) and its first
// clip of exactly `steps` steps, a Shadow-sized job (state 165, action 39) with a config of 20
// keys.
ShardInfo synthetic_info(int steps);

// `count` trajectories of `steps` steps (<= info.clip.num_steps) from `seed`; 5 warm-up rounds by the
// expert first, then student rounds. Every trajectory passes validate().
std::vector<Trajectory> synthetic_trajectories(const ShardInfo& info, int count, int steps, uint64_t seed);

}  // namespace pianola::dataset
