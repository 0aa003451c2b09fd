#include "common/music/trajectory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace pianola::music {
namespace {

constexpr int64_t kMaxSteps = int64_t{1} << 21;  // ~29 h at 20 Hz; guards against absurd songs

std::string seconds_text(double s) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f s", s);
  return buf;
}

std::string song_name(const Song& song) {
  if (!song.source.empty()) return song.source;
  if (!song.title.empty()) return song.title;
  return "song " + song.song_id;
}

}  // namespace

NoteTrajectory NoteTrajectory::slice(int start, int count) const {
  PIANOLA_CHECK(start >= 0 && count >= 0 && start <= num_steps() && count <= num_steps() - start, "slice out of range");
  return NoteTrajectory(std::vector<GoalStep>(steps_.begin() + start, steps_.begin() + start + count));
}

Result<NoteTrajectory> make_trajectory(const Song& song, const TrajectoryOptions& options) {
  const std::string name = song_name(song);
  if (song.notes.empty()) return invalid_argument(name + ": the song has no notes");
  if (!std::isfinite(song.stretch) || song.stretch <= 0)
    return invalid_argument(name + ": stretch " + std::to_string(song.stretch) + " must be a finite number > 0");
  if (!std::isfinite(options.control_dt) || options.control_dt <= 0)
    return invalid_argument(name + ": control_dt " + std::to_string(options.control_dt) + " s must be > 0");
  for (size_t i = 0; i < song.notes.size(); ++i) {
    const Note& n = song.notes[i];
    if (n.pitch < kLowestPitch || n.pitch >= kLowestPitch + kNumKeys)
      return invalid_argument(name + ": note " + std::to_string(i) + " has pitch " + std::to_string(n.pitch) +
                              ", outside the piano's 21..108");
    if (!std::isfinite(n.onset_s) || !std::isfinite(n.offset_s) || n.onset_s < 0 || n.offset_s < n.onset_s)
      return invalid_argument(name + ": note " + std::to_string(i) + " has onset " + seconds_text(n.onset_s) +
                              " and offset " + seconds_text(n.offset_s) + " (need 0 <= onset <= offset)");
  }
  for (size_t i = 0; i < song.sustain.size(); ++i)
    if (!std::isfinite(song.sustain[i].time_s) || song.sustain[i].time_s < 0)
      return invalid_argument(name + ": sustain event " + std::to_string(i) + " has time " +
                              seconds_text(song.sustain[i].time_s));

  // The arithmetic of note_seq's stretch_note_sequence (t * factor) and extract_subsequence
  // (t - start), then RoboPianist's piano roll (int(t * fps), ceil(t * fps)), in that order.
  const double stretch = song.stretch;
  const double fps = 1.0 / options.control_dt;
  double start = 0;  // stretched time that becomes 0
  double end = 0;    // stretched time of the last offset
  if (options.trim_silence) {
    start = song.notes.front().onset_s * stretch;
    for (const Note& n : song.notes) start = std::min(start, n.onset_s * stretch);
  }
  for (const Note& n : song.notes) end = std::max(end, n.offset_s * stretch);

  struct Span {
    double on, off;
    int key;
  };
  std::vector<Span> spans;
  spans.reserve(song.notes.size());
  double total = 0;
  for (const Note& n : song.notes) {
    const double on = n.onset_s * stretch;
    // extract_subsequence keeps only notes that start before its end time.
    if (options.trim_silence && on >= end) continue;
    const Span s{on - start, n.offset_s * stretch - start, n.pitch - kLowestPitch};
    total = std::max(total, s.off);
    spans.push_back(s);
  }
  if (spans.empty())
    return invalid_argument(name + ": every note is zero-length at " + seconds_text(start) +
                            ", so the song has no duration");
  const double steps_f = total * fps + 1;
  if (!(steps_f < static_cast<double>(kMaxSteps)))
    return invalid_argument(name + ": the song lasts " + seconds_text(total) + " after stretch, more than " +
                            std::to_string(kMaxSteps) + " control steps of " + seconds_text(options.control_dt));
  const int64_t num_steps = static_cast<int64_t>(steps_f);

  std::vector<std::bitset<kNumKeys>> active(static_cast<size_t>(num_steps)), onset(active.size());
  for (const Span& s : spans) {
    const int64_t first = static_cast<int64_t>(s.on * fps);
    int64_t last = static_cast<int64_t>(std::ceil(s.off * fps));
    last = std::min(std::max(last, first + 1), num_steps);  // at least one frame; slices clamp
    if (first >= num_steps) continue;
    for (int64_t t = first; t < last; ++t) active[static_cast<size_t>(t)].set(static_cast<size_t>(s.key));
    onset[static_cast<size_t>(first)].set(static_cast<size_t>(s.key));
  }

  // Sustain: value + 1 per frame (0 = no event), later events overwrite. With trimming, as
  // extract_subsequence does: the last event at or before the start is the state at time 0, events
  // at or after the end are dropped.
  std::vector<int> pedal(static_cast<size_t>(num_steps), 0);
  std::vector<SustainEvent> events = song.sustain;
  std::stable_sort(events.begin(), events.end(),
                   [](const SustainEvent& a, const SustainEvent& b) { return a.time_s < b.time_s; });
  const SustainEvent* before_start = nullptr;
  bool before_start_placed = !options.trim_silence;
  auto place = [&](double t, uint8_t value) {
    const int64_t frame = static_cast<int64_t>(t * fps);
    if (frame < num_steps) pedal[static_cast<size_t>(frame)] = value + 1;
  };
  for (const SustainEvent& e : events) {
    const double t = e.time_s * stretch;
    if (options.trim_silence) {
      if (t <= start) {
        before_start = &e;
        continue;
      }
      if (!before_start_placed) {
        if (before_start != nullptr) place(0.0, before_start->value);
        before_start_placed = true;
      }
      if (t >= end) break;
      place(t - start, e.value);
    } else {
      place(t, e.value);
    }
  }
  if (!before_start_placed && before_start != nullptr) place(0.0, before_start->value);

  std::vector<GoalStep> steps(static_cast<size_t>(num_steps));
  bool sustain = false;
  for (size_t t = 0; t < steps.size(); ++t) {
    // Re-strike gap: a key active the step before whose new onset lands here is released for a step.
    steps[t].keys = t > 0 ? active[t] & ~(active[t - 1] & onset[t]) : active[t];
    if (pedal[t] >= 1 && pedal[t] <= 64)
      sustain = false;
    else if (pedal[t] >= 65)
      sustain = true;
    steps[t].sustain = sustain;
  }
  return NoteTrajectory(std::move(steps));
}

std::vector<Clip> split_clips(const NoteTrajectory& trajectory, const std::string& song_id, int clip_steps) {
  PIANOLA_CHECK(clip_steps > 0, "clip_steps must be positive");
  std::vector<Clip> clips;
  for (int start = 0; start < trajectory.num_steps(); start += clip_steps) {
    Clip c;
    c.song_id = song_id;
    c.index = static_cast<uint32_t>(clips.size());
    c.start_step = static_cast<uint32_t>(start);
    c.num_steps = static_cast<uint32_t>(std::min(clip_steps, trajectory.num_steps() - start));
    clips.push_back(c);
  }
  return clips;
}

Result<NoteTrajectory> clip_trajectory(const Song& song, const Clip& clip, const TrajectoryOptions& options) {
  const std::string where = "clip " + std::to_string(clip.index) + " (steps " + std::to_string(clip.start_step) + ".." +
                            std::to_string(uint64_t{clip.start_step} + clip.num_steps) + ")";
  if (clip.song_id != song.song_id)
    return invalid_argument(where + " belongs to song '" + clip.song_id + "', not to '" + song.song_id + "' (" +
                            song_name(song) + ")");
  if (clip.num_steps == 0) return invalid_argument(where + " of " + song_name(song) + " is empty");
  auto trajectory = make_trajectory(song, options);
  if (!trajectory.ok()) return trajectory.status();
  const uint64_t steps = static_cast<uint64_t>(trajectory->num_steps());
  if (uint64_t{clip.start_step} + clip.num_steps > steps)
    return invalid_argument(where + " does not fit " + song_name(song) + ", which has " + std::to_string(steps) +
                            " control steps at " + std::to_string(options.control_dt) +
                            " s (a different song file, stretch or control_dt?)");
  return trajectory->slice(static_cast<int>(clip.start_step), static_cast<int>(clip.num_steps));
}

void goal_window(const NoteTrajectory& trajectory, int t, std::span<float> out) {
  PIANOLA_CHECK(out.size() == static_cast<size_t>(kGoalDim), "goal_window needs kGoalDim floats");
  PIANOLA_CHECK(t >= 0, "goal_window at a negative step");
  std::fill(out.begin(), out.end(), 0.0f);
  for (int row = 0; row < kGoalRows; ++row) {
    const int64_t step = int64_t{t} + row;
    if (step >= trajectory.num_steps()) break;
    const GoalStep& g = trajectory.step(static_cast<int>(step));
    float* r = out.data() + row * kGoalRowDim;
    for (int k = 0; k < kNumKeys; ++k) r[k] = g.keys[static_cast<size_t>(k)] ? 1.0f : 0.0f;
    r[kNumKeys] = g.sustain ? 1.0f : 0.0f;
  }
}

}  // namespace pianola::music
