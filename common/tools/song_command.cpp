// `pianola song inspect FILE`: what pianola understood of a MIDI file, before it is trained on.
#include <algorithm>
#include <cstdio>
#include <string>

#include "common/cli/args.h"
#include "common/json.h"
#include "common/music/midi.h"
#include "common/music/trajectory.h"
#include "common/tools/commands.h"

namespace pianola {
namespace {

constexpr double kDefaultStretch = 1.25;  // RP1M

constexpr const char* kUsage =
    "usage: pianola song inspect FILE [--notes-csv | --json] [--stretch X]\n"
    "\n"
    "inspect   read a Standard MIDI File as pianola does and print its format, tracks, division, notes,\n"
    "          duration, sustain events, song id, and the control steps and 550-step clips it makes at\n"
    "          20 Hz after the stretch (default 1.25, as RP1M) and trimming the silence\n"
    "          (--notes-csv: the notes as CSV onset_s,offset_s,pitch,velocity,channel,track,\n"
    "          offset_sustained_s, times in s from the start of the file before any stretch;\n"
    "          --json: one JSON object)\n";

const std::vector<FlagSpec> kFlags = {
    {"notes-csv", false, "print the notes as CSV instead of the summary"},
    {"json", false, "print the summary as one JSON object"},
    {"stretch", true, "time stretch factor > 0 for steps and clips (default 1.25; > 1 = slower)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) {
  std::fprintf(stderr, "pianola song: %s\n", st.message().c_str());
  return 1;
}

int usage_error(const std::string& message) {
  std::fprintf(stderr, "pianola song: %s\n%s", message.c_str(), kUsage);
  return 2;
}

void print_notes_csv(const music::MidiFile& midi) {
  std::printf("onset_s,offset_s,pitch,velocity,channel,track,offset_sustained_s\n");
  for (const auto& n : midi.notes)
    std::printf("%.6f,%.6f,%d,%d,%d,%d,%.6f\n", n.onset_s, n.offset_s, n.pitch, n.velocity, n.channel, n.track,
                n.offset_sustained_s);
}

std::string division_text(const music::MidiFile& midi) {
  if (midi.smpte_fps == 0) return std::to_string(midi.division) + " ticks per quarter note";
  return "SMPTE " + std::string(midi.smpte_fps == 29 ? "29.97" : std::to_string(midi.smpte_fps)) + " fps, " +
         std::to_string(midi.division) + " ticks per frame";
}

int inspect(const std::string& path, const Args& args) {
  auto stretch = args.get_double("stretch", kDefaultStretch);
  if (!stretch.ok()) return usage_error(stretch.status().message());
  if (!(*stretch > 0) || *stretch > 1e6) return usage_error("--stretch must be a number > 0");
  const bool json = args.has("json");
  if (json && args.has("notes-csv")) return usage_error("give --notes-csv or --json, not both");

  auto midi = music::read_midi_file(path);
  if (!midi.ok()) return fail(midi.status());
  if (args.has("notes-csv")) {
    print_notes_csv(*midi);
    return 0;
  }
  auto song = music::song_from_midi(*midi, path, *stretch);
  if (!song.ok()) return fail(song.status());
  const music::TrajectoryOptions options;
  auto trajectory = music::make_trajectory(*song, options);
  if (!trajectory.ok()) return fail(trajectory.status());
  const auto clips = music::split_clips(*trajectory, song->song_id);

  double first_onset = midi->notes.front().onset_s, last_offset = 0;
  int min_pitch = 127, max_pitch = 0;
  for (const auto& n : midi->notes) {
    first_onset = std::min(first_onset, n.onset_s);
    last_offset = std::max(last_offset, n.offset_s);
    min_pitch = std::min<int>(min_pitch, n.pitch);
    max_pitch = std::max<int>(max_pitch, n.pitch);
  }
  const int steps = trajectory->num_steps();
  const int last_clip_steps = clips.empty() ? 0 : static_cast<int>(clips.back().num_steps);

  if (json) {
    std::printf(
        "{\"file\":%s,\"title\":%s,\"song_id\":%s,\"format\":%d,\"tracks\":%d,\"division\":%d,\"smpte_fps\":%d,"
        "\"notes\":%zu,\"min_pitch\":%d,\"max_pitch\":%d,\"duration_s\":%.6f,\"first_onset_s\":%.6f,"
        "\"last_offset_s\":%.6f,\"sustain_events\":%zu,\"stretch\":%.6g,\"control_dt_s\":%.6g,\"steps\":%d,"
        "\"clip_steps\":%d,\"clips\":%zu,\"last_clip_steps\":%d}\n",
        json_quote(path).c_str(), json_quote(song->title).c_str(), json_quote(song->song_id).c_str(), midi->format,
        midi->num_tracks, midi->division, midi->smpte_fps, midi->notes.size(), min_pitch, max_pitch, midi->duration_s,
        first_onset, last_offset, midi->sustain.size(), *stretch, options.control_dt, steps, music::kClipSteps,
        clips.size(), last_clip_steps);
    return 0;
  }
  std::printf("file        %s\n", path.c_str());
  std::printf("song id     %s\n", song->song_id.c_str());
  std::printf("format      %d, %d track%s, %s\n", midi->format, midi->num_tracks, midi->num_tracks == 1 ? "" : "s",
              division_text(*midi).c_str());
  std::printf("notes       %zu, pitch %d..%d\n", midi->notes.size(), min_pitch, max_pitch);
  std::printf("duration    %.3f s (last event); music from %.3f s to %.3f s\n", midi->duration_s, first_onset,
              last_offset);
  std::printf("sustain     %zu CC64 event%s\n", midi->sustain.size(), midi->sustain.size() == 1 ? "" : "s");
  std::printf("steps       %d control steps of %.3g s at stretch %.6g, silence trimmed\n", steps, options.control_dt,
              *stretch);
  std::printf("clips       %zu of up to %d steps (last: %d)\n", clips.size(), music::kClipSteps, last_clip_steps);
  return 0;
}

int run_song(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 2, kFlags, false);
  if (!args.ok()) return usage_error(args.status().message());
  const auto& pos = args->positionals();
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return 0;
  }
  if (pos.empty()) return usage_error("give a verb");
  if (pos[0] != "inspect") return usage_error("unknown verb '" + pos[0] + "'");
  if (pos.size() != 2) return usage_error("song inspect takes one FILE");
  return inspect(pos[1], *args);
}

}  // namespace

Command song_command() { return {"song", "inspect a MIDI file as pianola reads it", &run_song}; }

}  // namespace pianola
