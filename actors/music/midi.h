// Standard MIDI File reading: the exact notes and sustain-pedal events of a .mid file.
//
// Supports SMF format 0 and 1 (format 2 is rejected), the tempo map (120 bpm until the first Set
// Tempo, tempo events from any track of a format-1 file apply to all tracks), running status,
// SMPTE division, note-on with velocity 0 as note-off, FIFO pairing of overlapping notes on one key
// (first on, first off), and CC64 sustain. A note still sounding at the end of its track ends
// at the track's last event. Times are seconds from the start of the file, before any stretch.
//
// Bad input (truncated chunk, bad header, a note outside the 88 piano keys, no notes at all) gives
// one Status naming the file, the byte offset or track, and what is wrong. Thread-safe: pure functions.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola::music {

// One note as the file gives it, with where it came from (for `pianola song inspect` and tests).
struct MidiNote {
  uint8_t pitch = 0;     // MIDI pitch; the piano has 21 (A0) .. 108 (C8)
  uint8_t velocity = 0;  // of the note-on, 1..127
  double onset_s = 0;
  double offset_s = 0;            // the note-off (or track end)
  double offset_sustained_s = 0;  // offset extended while CC64 >= 64, never past the next onset of the same key
  uint8_t channel = 0;
  uint16_t track = 0;
};

struct MidiFile {
  int format = 0;       // 0 or 1
  int num_tracks = 0;
  int division = 0;     // ticks per quarter note (or SMPTE ticks per frame for SMPTE files)
  std::vector<MidiNote> notes;            // sorted by (onset, pitch, track)
  std::vector<SustainEvent> sustain;      // CC64 events of all channels, sorted by time
  double duration_s = 0;                  // time of the last event of any track
};

// Parses a whole file held in memory. `name` is used in error messages only.
Result<MidiFile> parse_midi(std::span<const uint8_t> bytes, const std::string& name);

// Reads and parses `path`.
Result<MidiFile> read_midi_file(const std::string& path);

// The song pianola trains on: notes (without the pedal extension: the pedal is its own goal),
// sustain events, a content-hash song_id (hex of a hash of notes and sustain), title = file stem,
// source = file name. Rejects a file with no notes, or with notes outside 21..108, naming the first
// offending note (pitch, onset, track).
Result<Song> song_from_midi(const MidiFile& midi, const std::string& path, double stretch);

// read_midi_file + song_from_midi.
Result<Song> load_song(const std::string& path, double stretch);

}  // namespace pianola::music
