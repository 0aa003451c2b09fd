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
//
// The arithmetic follows the reference order exactly (times multiplied by the stretch, then the
// start subtracted, then int(t*fps) / ceil(t*fps) with fps = 1/control_dt), so frame boundaries
// land where RoboPianist puts them. Trimming copies note_seq's extract_subsequence(start, end):
// notes that start at or after the end (zero-length notes at the very end) are dropped, the last
// sustain event at or before the start gives the pedal state at time 0, sustain events at or after
// the end are dropped. Sustain events of all channels drive the one pedal.
//
// Thread safety: free functions are pure; a NoteTrajectory is an immutable value once built (const
// methods may be called from any number of threads).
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

using pianola::kGoalDim;  // 979 = kGoalRows x kGoalRowDim (common/messages.h)

inline constexpr int kNumKeys = 88;
inline constexpr int kLowestPitch = 21;  // A0 = key 0
inline constexpr int kClipSteps = 550;   // RP1M: every specialist trains on 550 control steps
inline constexpr int kLookahead = 10;    // goal rows = current + 10 future steps
inline constexpr int kGoalRows = kLookahead + 1;
inline constexpr int kGoalRowDim = kNumKeys + 1;  // 88 keys then sustain
static_assert(kGoalRows * kGoalRowDim == kGoalDim);

struct TrajectoryOptions {
  double control_dt = 0.05;  // s per control step (20 Hz)
  bool trim_silence = true;  // RP1M: yes
};

// One control step (control_dt seconds) of the note trajectory.
struct GoalStep {
  std::bitset<kNumKeys> keys;  // key k = MIDI pitch k + 21
  bool sustain = false;
};

// What should be down at every control step of a song (or clip); step 0 is the episode's first.
class NoteTrajectory {
 public:
  NoteTrajectory() = default;
  explicit NoteTrajectory(std::vector<GoalStep> steps) : steps_(std::move(steps)) {}

  // Number of control steps (the episode length).
  int num_steps() const { return static_cast<int>(steps_.size()); }
  // Step t, 0 <= t < num_steps() (std::out_of_range otherwise: a bug in the caller).
  const GoalStep& step(int t) const { return steps_.at(static_cast<size_t>(t)); }
  const std::vector<GoalStep>& steps() const { return steps_; }

  // The steps [start, start + count) as a trajectory of their own (a clip is an episode). The range
  // must lie inside the trajectory (PIANOLA_CHECK; clip_trajectory validates clips from outside).
  NoteTrajectory slice(int start, int count) const;

 private:
  std::vector<GoalStep> steps_;
};

// The trajectory of `song` (its `stretch` is applied). Fails (kInvalidArgument, naming the song's
// source) on a song with no notes, a stretch or control_dt that is not finite and > 0, a note
// outside 21..108 or with negative or reversed times, a negative sustain time, or a song longer
// than 2^21 control steps.
Result<NoteTrajectory> make_trajectory(const Song& song, const TrajectoryOptions& options = {});

// The song cut into consecutive clips of `clip_steps` (> 0) steps, numbered from 0; the last one
// may be shorter, none is empty (an empty trajectory gives no clips).
std::vector<Clip> split_clips(const NoteTrajectory& trajectory, const std::string& song_id,
                              int clip_steps = kClipSteps);

// The trajectory of one clip: make_trajectory(song).slice(clip.start_step, clip.num_steps), with a
// clear error (kInvalidArgument) when the clip does not fit the song: another song_id, an empty
// clip, or steps past the song's end (changed file, stretch or control_dt).
Result<NoteTrajectory> clip_trajectory(const Song& song, const Clip& clip, const TrajectoryOptions& options = {});

// Writes the goal window at step t (>= 0) into out (exactly kGoalDim floats, PIANOLA_CHECK): rows
// t..t+10, each [88 keys, sustain] as 0/1, rows past the end of the trajectory all zero.
void goal_window(const NoteTrajectory& trajectory, int t, std::span<float> out);

// The goal step an observation shows at time index t (0..num_steps) of a num_steps-step episode:
// t itself, except that the terminal observation (t == num_steps) repeats the last step's goal, as
// the reference task does. Learners rebuild observations from (clip, t) with this and goal_window.
inline int observation_goal_step(int t, int num_steps) { return t < num_steps ? t : num_steps - 1; }

}  // namespace pianola::music
