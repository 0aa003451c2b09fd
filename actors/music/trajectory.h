// From a song to what the task needs every control step: which keys should be down, whether the
// sustain pedal should be down, in clips of at most 550 steps, and the goal window the policy sees.
//
// Conventions of the reference task (RoboPianist, ../shared/reference/robopianist-facts.md §9):
// stretch first (times x factor), then trim silence (shift so the first onset is at 0, end at the
// last offset), then a piano roll at fps = 1/control_dt with int(total_time*fps + 1) steps; a note
// occupies frames [int(onset*fps), ceil(offset*fps)), at least one frame; a key is released for a
// step when it was active the step before and a new onset of that key lands on this step (re-strike
// gap). Sustain: each CC64 event at frame int(time*fps), later events in a frame overwrite, value
// >= 64 on, no event holds the previous state, initially off.
#pragma once

#include <array>
#include <bitset>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola::music {

inline constexpr int kNumKeys = 88;
inline constexpr int kLowestPitch = 21;   // A0 = key 0
inline constexpr int kClipSteps = 550;    // RP1M: every specialist trains on 550 control steps
inline constexpr int kLookahead = 10;     // goal rows = current + 10 future steps
inline constexpr int kGoalRows = kLookahead + 1;
inline constexpr int kGoalRowDim = kNumKeys + 1;  // 88 keys then sustain
static_assert(kGoalRows * kGoalRowDim == kGoalDim);

struct TrajectoryOptions {
  double control_dt = 0.05;   // s per control step (20 Hz)
  bool trim_silence = true;   // RP1M: yes
};

// One control step of the note trajectory.
struct GoalStep {
  std::bitset<kNumKeys> keys;  // key k = MIDI pitch k + 21
  bool sustain = false;
};

class NoteTrajectory {
 public:
  NoteTrajectory() = default;
  explicit NoteTrajectory(std::vector<GoalStep> steps) : steps_(std::move(steps)) {}

  int num_steps() const { return static_cast<int>(steps_.size()); }
  const GoalStep& step(int t) const { return steps_.at(static_cast<size_t>(t)); }
  const std::vector<GoalStep>& steps() const { return steps_; }

  // The steps [start, start + count) as a trajectory of their own (a clip is an episode).
  NoteTrajectory slice(int start, int count) const;

 private:
  std::vector<GoalStep> steps_;
};

// The trajectory of `song` (its `stretch` is applied). Fails on a song with no notes.
Result<NoteTrajectory> make_trajectory(const Song& song, const TrajectoryOptions& options = {});

// The song cut into consecutive clips of kClipSteps (the last one may be shorter, never empty).
std::vector<Clip> split_clips(const NoteTrajectory& trajectory, const std::string& song_id,
                              int clip_steps = kClipSteps);

// The trajectory of one clip: make_trajectory(song).slice(clip.start_step, clip.num_steps), with a
// clear error when the clip does not fit the song (wrong song, changed file).
Result<NoteTrajectory> clip_trajectory(const Song& song, const Clip& clip, const TrajectoryOptions& options = {});

// Writes the goal window at step t into out (kGoalDim floats): rows t..t+10, each [88 keys, sustain]
// as 0/1, rows past the end of the trajectory all zero.
void goal_window(const NoteTrajectory& trajectory, int t, std::span<float> out);

}  // namespace pianola::music
