// Standard MIDI File reading: the exact notes and sustain-pedal events of a .mid file.
//
// Supports SMF format 0 and 1 (format 2 is rejected), the tempo map (120 bpm = 500000 us per quarter
// note until the first Set Tempo; in a format-1 file, tempo events of any track apply to all
// tracks), running status (meta and sysex events cancel it, as the SMF 1.0 spec says), SMPTE
// division (tempo events are then ignored), note-on with velocity 0 as note-off, FIFO pairing of
// overlapping notes on one key and channel of a track (a note-off ends the oldest sounding note, as
// mido, pretty_midi and note_seq do), and CC64 sustain. A note still sounding at the end of its
// track ends at the track's End of Track event (or its last event when that is missing). Unknown
// chunks with a printable 4-character id are skipped, as the spec asks; data after the last
// declared track is ignored. Times are seconds from the start of the file, before any stretch; they
// are computed from absolute ticks with the arithmetic of pretty_midi (the reader RoboPianist's
// note_seq uses): seconds per tick = 60 / ((6e7 / tempo_us) * ticks_per_quarter), accumulated per
// tempo segment.
//
// Bad input gives one Status whose message names the file, the byte offset (and track) and what is
// wrong: kNotFound for a missing file, kCorrupt for structural damage (truncated file, bad chunk id,
// chunk length past the end of the file, bad header, a variable-length quantity longer than 4 bytes,
// an event running past its chunk, a data byte without running status), kInvalidArgument for a
// well-formed file pianola does not take (format 2, and in song_from_midi: no notes, a note outside
// the 88 keys, a bad stretch). No byte sequence crashes the reader.
//
// Thread safety: all functions are pure (no shared state) and may be called from any thread.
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
  uint8_t pitch = 0;     // MIDI pitch 0..127; the piano has 21 (A0) .. 108 (C8)
  uint8_t velocity = 0;  // of the note-on, 1..127
  double onset_s = 0;    // s from the start of the file
  double offset_s = 0;   // s; the note-off (or the end of the track); >= onset_s
  // s; offset_s, or for a note released while CC64 >= 64 on its channel, the next pedal-up on that
  // channel (the end of the file if the pedal is never lifted), but never past the next onset of
  // the same pitch on the same channel (note_seq / RoboPianist convention, as in the corpus CSVs).
  // Pedal events at the same tick as the note-off count as before it. Always >= offset_s.
  double offset_sustained_s = 0;
  uint8_t channel = 0;  // 0..15
  uint16_t track = 0;   // 0-based, in file order
};

struct MidiFile {
  int format = 0;      // 0 or 1
  int num_tracks = 0;  // track chunks read (= the header's count)
  int division = 0;    // ticks per quarter note, or for SMPTE files ticks per frame
  int smpte_fps = 0;   // 0 for tick-per-quarter files; 24, 25, 29 (meaning 29.97) or 30 for SMPTE
  // Sorted by (onset tick, track, channel, pitch, offset tick, file order): the order of the
  // corpus CSVs (onset_s, then track).
  std::vector<MidiNote> notes;
  std::vector<SustainEvent> sustain;  // CC64 events of all channels and tracks, by (time, track, file order)
  double duration_s = 0;              // s; time of the last event (End of Track included) of any track
};

// Parses a whole file held in memory. `name` is used in error messages only.
Result<MidiFile> parse_midi(std::span<const uint8_t> bytes, const std::string& name);

// Reads and parses `path` (at most 64 MiB).
Result<MidiFile> read_midi_file(const std::string& path);

// The song pianola trains on: notes (onset_s/offset_s without the pedal extension: the pedal is its
// own goal), sustain events, stretch = `stretch` (applied later by make_trajectory; the notes stay
// in file time), title = file stem, source = file name without directories, and song_id =
// song_content_id(song) (common/music/builtin.h: 16 hex digits of a 64-bit FNV-1a hash of the
// notes, sustain events and stretch), so the same music gets the same id whatever the file is
// called. Rejects (kInvalidArgument, message starting with `path`) a file with no notes, a note
// outside 21..108 (naming the first one in note order: pitch, onset s, track), and a stretch that is
// not a finite number > 0.
Result<Song> song_from_midi(const MidiFile& midi, const std::string& path, double stretch);

// read_midi_file + song_from_midi.
Result<Song> load_song(const std::string& path, double stretch);

}  // namespace pianola::music
