#include "common/music/midi.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <map>
#include <optional>
#include <tuple>

#include "common/music/builtin.h"  // song_content_id

namespace pianola::music {
namespace {

constexpr size_t kMaxFileBytes = size_t{64} << 20;
constexpr uint32_t kDefaultTempoUs = 500000;  // 120 bpm
constexpr uint8_t kSustainController = 64;

std::string hex_byte(uint8_t b) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02X", b);
  return buf;
}

// The 4 bytes of a chunk id, printable or as hex.
std::string chunk_id_text(std::span<const uint8_t> id) {
  std::string out = "'";
  bool printable = true;
  for (uint8_t c : id) printable = printable && c >= 0x20 && c < 0x7F;
  if (printable) return out + std::string(id.begin(), id.end()) + "'";
  std::string hex;
  for (uint8_t c : id) hex += (hex.empty() ? "" : " ") + hex_byte(c);
  return "(bytes " + hex + ")";
}

uint32_t be32(std::span<const uint8_t> b, size_t at) {
  return (uint32_t{b[at]} << 24) | (uint32_t{b[at + 1]} << 16) | (uint32_t{b[at + 2]} << 8) | uint32_t{b[at + 3]};
}
uint16_t be16(std::span<const uint8_t> b, size_t at) { return static_cast<uint16_t>((b[at] << 8) | b[at + 1]); }

struct RawNote {
  uint64_t on_tick = 0;
  uint64_t off_tick = 0;
  uint8_t pitch = 0, velocity = 0, channel = 0;
  uint16_t track = 0;
  uint64_t order = 0;  // file order of the note-on, for a total sort
};

struct RawSustain {
  uint64_t tick = 0;
  uint16_t track = 0;
  uint64_t order = 0;
  uint8_t channel = 0, value = 0;
};

struct RawTempo {
  uint64_t tick = 0;
  uint16_t track = 0;
  uint64_t order = 0;
  uint32_t tempo_us = 0;
};

struct Parsed {
  std::vector<RawNote> notes;
  std::vector<RawSustain> sustain;
  std::vector<RawTempo> tempos;
  std::vector<uint64_t> track_end_ticks;
};

// Reads one track chunk's events [begin, end) of `bytes`.
class TrackParser {
 public:
  TrackParser(std::span<const uint8_t> bytes, size_t begin, size_t end, uint16_t track, const std::string& name,
              Parsed& out)
      : bytes_(bytes), pos_(begin), end_(end), track_(track), name_(name), out_(out) {}

  Status run() {
    uint64_t tick = 0;
    int running = -1;  // running status, -1 for none; meta and sysex events cancel it
    while (pos_ < end_) {
      const size_t event_at = pos_;
      uint32_t delta = 0;
      PIANOLA_RETURN_IF_ERROR(read_vlq(delta));
      tick += delta;
      if (pos_ >= end_) return truncated(event_at, "an event (delta time without an event)");
      uint8_t status = bytes_[pos_];
      const size_t status_at = pos_;
      if (status < 0x80) {
        if (running < 0)
          return error(status_at, "data byte " + hex_byte(status) +
                                      " where a status byte was expected (no running status in effect: "
                                      "the track starts here or a meta/sysex event cancelled it)");
        status = static_cast<uint8_t>(running);  // the byte at pos_ is the first data byte
      } else {
        ++pos_;
      }
      if (status == 0xFF) {
        running = -1;
        bool end_of_track = false;
        PIANOLA_RETURN_IF_ERROR(read_meta(tick, event_at, end_of_track));
        if (end_of_track) break;
        continue;
      }
      if (status == 0xF0 || status == 0xF7) {
        running = -1;
        uint32_t len = 0;
        PIANOLA_RETURN_IF_ERROR(read_vlq(len));
        if (len > end_ - pos_) return truncated(event_at, "a sysex event of " + std::to_string(len) + " bytes");
        pos_ += len;
        continue;
      }
      if (status >= 0xF0)
        return error(status_at, "status byte " + hex_byte(status) +
                                    " (a system common or real-time message) is not allowed in a MIDI file");
      running = status;
      const int num_data = (status >> 4) == 0xC || (status >> 4) == 0xD ? 1 : 2;
      uint8_t data[2] = {0, 0};
      for (int i = 0; i < num_data; ++i) {
        if (pos_ >= end_) return truncated(event_at, "a channel message");
        data[i] = bytes_[pos_];
        if (data[i] >= 0x80)
          return error(pos_, "data byte " + hex_byte(data[i]) + " of channel message " + hex_byte(status) +
                                 " has its top bit set");
        ++pos_;
      }
      channel_message(tick, status, data[0], data[1]);
    }
    // Notes still sounding end with the track.
    for (auto& [key, queue] : pending_)
      for (const Pending& p : queue)
        add_note(p, tick, static_cast<uint8_t>(key >> 7), static_cast<uint8_t>(key & 0x7F));
    out_.track_end_ticks.push_back(tick);
    return Status::success();
  }

 private:
  struct Pending {
    uint64_t tick;
    uint8_t velocity;
    uint64_t order;
  };

  Status error(size_t at, const std::string& what) const {
    return corrupt(name_ + ": track " + std::to_string(track_) + ", byte " + std::to_string(at) + ": " + what);
  }
  Status truncated(size_t at, const std::string& what) const {
    return error(at, what + " runs past the end of the track chunk (which ends at byte " + std::to_string(end_) +
                         "); the file is truncated or the chunk length is wrong");
  }

  Status read_vlq(uint32_t& value) {
    const size_t at = pos_;
    value = 0;
    for (int i = 0; i < 4; ++i) {
      if (pos_ >= end_) return truncated(at, "a variable-length quantity");
      const uint8_t b = bytes_[pos_++];
      value = (value << 7) | (b & 0x7F);
      if (b < 0x80) return Status::success();
    }
    return error(at, "variable-length quantity longer than 4 bytes");
  }

  Status read_meta(uint64_t tick, size_t event_at, bool& end_of_track) {
    if (pos_ >= end_) return truncated(event_at, "a meta event");
    const uint8_t type = bytes_[pos_++];
    uint32_t len = 0;
    PIANOLA_RETURN_IF_ERROR(read_vlq(len));
    if (len > end_ - pos_)
      return truncated(event_at, "meta event " + hex_byte(type) + " of " + std::to_string(len) + " bytes");
    const size_t data_at = pos_;
    pos_ += len;
    if (type == 0x2F) end_of_track = true;
    if (type == 0x51) {
      if (len != 3)
        return error(event_at, "Set Tempo meta event has " + std::to_string(len) + " data bytes (must be 3)");
      const uint32_t tempo =
          (uint32_t{bytes_[data_at]} << 16) | (uint32_t{bytes_[data_at + 1]} << 8) | uint32_t{bytes_[data_at + 2]};
      if (tempo == 0) return error(event_at, "Set Tempo of 0 microseconds per quarter note");
      out_.tempos.push_back({tick, track_, order_++, tempo});
    }
    return Status::success();
  }

  void channel_message(uint64_t tick, uint8_t status, uint8_t d1, uint8_t d2) {
    const uint8_t kind = status >> 4;
    const uint8_t channel = status & 0x0F;
    const int key = channel * 128 + d1;
    if (kind == 0x9 && d2 > 0) {
      pending_[key].push_back({tick, d2, order_++});
    } else if (kind == 0x8 || kind == 0x9) {
      auto it = pending_.find(key);
      if (it == pending_.end() || it->second.empty()) return;  // a note-off without a note: ignored
      add_note(it->second.front(), tick, channel, d1);         // first in, first out
      it->second.pop_front();
    } else if (kind == 0xB && d1 == kSustainController) {
      out_.sustain.push_back({tick, track_, order_++, channel, d2});
    }
  }

  void add_note(const Pending& p, uint64_t off_tick, uint8_t channel, uint8_t pitch) {
    out_.notes.push_back({p.tick, off_tick, pitch, p.velocity, channel, track_, p.order});
  }

  std::span<const uint8_t> bytes_;
  size_t pos_;
  const size_t end_;
  const uint16_t track_;
  const std::string& name_;
  Parsed& out_;
  uint64_t order_ = 0;
  std::map<int, std::deque<Pending>> pending_;  // channel * 128 + pitch -> sounding notes, oldest first
};

// Ticks -> seconds: the tempo map as pretty_midi computes it (segment start time + scale * ticks).
class TempoMap {
 public:
  // Tick-per-quarter file.
  TempoMap(int ppq, std::vector<RawTempo> tempos) {
    std::stable_sort(tempos.begin(), tempos.end(), [](const RawTempo& a, const RawTempo& b) {
      return std::tie(a.tick, a.track, a.order) < std::tie(b.tick, b.track, b.order);
    });
    auto scale_of = [ppq](double tempo_us) { return 60.0 / ((6e7 / tempo_us) * ppq); };
    segments_.push_back({0, 0.0, scale_of(kDefaultTempoUs)});
    for (const RawTempo& t : tempos) {
      const double scale = scale_of(t.tempo_us);
      Segment& last = segments_.back();
      if (t.tick == last.tick) {
        last.scale = scale;  // a later tempo at the same tick wins
      } else if (scale != last.scale) {
        segments_.push_back({t.tick, last.time_s + last.scale * static_cast<double>(t.tick - last.tick), scale});
      }
    }
  }
  // SMPTE file: a fixed number of ticks per second.
  explicit TempoMap(double seconds_per_tick) { segments_.push_back({0, 0.0, seconds_per_tick}); }

  double seconds(uint64_t tick) const {
    auto it = std::upper_bound(segments_.begin(), segments_.end(), tick,
                               [](uint64_t t, const Segment& s) { return t < s.tick; });
    const Segment& s = *(it - 1);
    return s.time_s + s.scale * static_cast<double>(tick - s.tick);
  }

 private:
  struct Segment {
    uint64_t tick;
    double time_s;
    double scale;  // s per tick
  };
  std::vector<Segment> segments_;
};

// offset_sustained in ticks for every note (see MidiNote::offset_sustained_s).
std::vector<uint64_t> sustained_offsets(const std::vector<RawNote>& notes, const std::vector<RawSustain>& sustain,
                                        uint64_t file_end_tick) {
  std::vector<std::vector<std::pair<uint64_t, uint8_t>>> pedal(16);  // per channel, by tick then file order
  for (const RawSustain& s : sustain) pedal[s.channel].push_back({s.tick, s.value});
  // next_up[c][i]: tick of the first pedal-up (value < 64) at index >= i on channel c, or the file end.
  std::vector<std::vector<uint64_t>> next_up(16);
  for (int c = 0; c < 16; ++c) {
    next_up[c].assign(pedal[c].size() + 1, file_end_tick);
    for (size_t i = pedal[c].size(); i-- > 0;)
      next_up[c][i] = pedal[c][i].second < 64 ? pedal[c][i].first : next_up[c][i + 1];
  }
  std::map<int, std::vector<uint64_t>> onsets;  // channel * 128 + pitch -> sorted onset ticks
  for (const RawNote& n : notes) onsets[n.channel * 128 + n.pitch].push_back(n.on_tick);
  for (auto& [key, ticks] : onsets) std::sort(ticks.begin(), ticks.end());

  std::vector<uint64_t> out;
  out.reserve(notes.size());
  for (const RawNote& n : notes) {
    const auto& events = pedal[n.channel];
    // Pedal state after every event at or before the note-off.
    auto after = std::upper_bound(events.begin(), events.end(), n.off_tick,
                                  [](uint64_t t, const std::pair<uint64_t, uint8_t>& e) { return t < e.first; });
    const bool down = after != events.begin() && (after - 1)->second >= 64;
    if (!down) {
      out.push_back(n.off_tick);
      continue;
    }
    uint64_t end = next_up[n.channel][static_cast<size_t>(after - events.begin())];
    const auto& same_key = onsets[n.channel * 128 + n.pitch];
    auto next = std::lower_bound(same_key.begin(), same_key.end(), n.off_tick);
    if (next != same_key.end()) end = std::min(end, *next);
    out.push_back(std::max(end, n.off_tick));
  }
  return out;
}

}  // namespace

Result<MidiFile> parse_midi(std::span<const uint8_t> bytes, const std::string& name) {
  auto header_error = [&](size_t at, const std::string& what) {
    return corrupt(name + ": byte " + std::to_string(at) + ": " + what);
  };
  if (bytes.size() < 4 || std::memcmp(bytes.data(), "MThd", 4) != 0) {
    if (bytes.empty()) return header_error(0, "the file is empty, not a Standard MIDI File");
    return header_error(0, "not a Standard MIDI File: it starts with " +
                               chunk_id_text(bytes.first(std::min<size_t>(4, bytes.size()))) +
                               ", not the header chunk 'MThd'");
  }
  if (bytes.size() < 14)
    return header_error(bytes.size(), "the file ends inside the header chunk (" + std::to_string(bytes.size()) +
                                          " bytes; a header needs 14): truncated");
  const uint32_t header_len = be32(bytes, 4);
  if (header_len < 6) return header_error(4, "header chunk length " + std::to_string(header_len) + " is less than 6");
  if (header_len > bytes.size() - 8)
    return header_error(4, "header chunk length " + std::to_string(header_len) + " runs past the end of the file (" +
                               std::to_string(bytes.size()) + " bytes)");
  MidiFile file;
  file.format = be16(bytes, 8);
  const int declared_tracks = be16(bytes, 10);
  const uint16_t division = be16(bytes, 12);
  if (file.format == 2)
    return invalid_argument(name +
                            ": SMF format 2 (independent sequences) is not supported; convert the file to "
                            "format 0 or 1");
  if (file.format > 2) return header_error(8, "unknown SMF format " + std::to_string(file.format));
  if (declared_tracks == 0) return header_error(10, "the header declares 0 tracks");
  if (file.format == 0 && declared_tracks != 1)
    return header_error(10,
                        "a format-0 file must have 1 track, the header declares " + std::to_string(declared_tracks));
  std::optional<TempoMap> smpte_map;
  if (division & 0x8000) {
    const int fps = -static_cast<int>(static_cast<int8_t>(division >> 8));
    const int ticks_per_frame = division & 0xFF;
    if (fps != 24 && fps != 25 && fps != 29 && fps != 30)
      return header_error(12, "SMPTE division with " + std::to_string(fps) +
                                  " frames per second (must be 24, 25, "
                                  "29 or 30)");
    if (ticks_per_frame == 0) return header_error(12, "SMPTE division with 0 ticks per frame");
    file.smpte_fps = fps;
    file.division = ticks_per_frame;
    const double real_fps = fps == 29 ? 30000.0 / 1001.0 : fps;
    smpte_map.emplace(1.0 / (real_fps * ticks_per_frame));
  } else {
    if (division == 0) return header_error(12, "division of 0 ticks per quarter note");
    file.division = division;
  }

  Parsed parsed;
  size_t pos = 8 + header_len;
  while (file.num_tracks < declared_tracks) {
    if (pos >= bytes.size())
      return header_error(pos, "the file ends after " + std::to_string(file.num_tracks) + " of " +
                                   std::to_string(declared_tracks) + " declared tracks: truncated");
    if (bytes.size() - pos < 8)
      return header_error(pos, "the file ends inside a chunk header (" + std::to_string(bytes.size() - pos) +
                                   " of 8 bytes): truncated");
    const auto id = bytes.subspan(pos, 4);
    const uint32_t len = be32(bytes, pos + 4);
    const bool is_track = std::memcmp(id.data(), "MTrk", 4) == 0;
    const std::string what = is_track ? "track chunk " + std::to_string(file.num_tracks) : "chunk " + chunk_id_text(id);
    if (!is_track) {
      const bool printable = std::all_of(id.begin(), id.end(), [](uint8_t c) { return c >= 0x20 && c < 0x7F; });
      if (!printable)
        return header_error(pos, "bad chunk id " + chunk_id_text(id) + " where track chunk " +
                                     std::to_string(file.num_tracks) + " ('MTrk') was expected");
    }
    if (len > bytes.size() - pos - 8)
      return header_error(pos + 4, what + " declares " + std::to_string(len) + " bytes but only " +
                                       std::to_string(bytes.size() - pos - 8) +
                                       " remain in the file: truncated, or a wrong chunk length");
    if (is_track) {
      TrackParser parser(bytes, pos + 8, pos + 8 + len, static_cast<uint16_t>(file.num_tracks), name, parsed);
      PIANOLA_RETURN_IF_ERROR(parser.run());
      ++file.num_tracks;
    }
    pos += 8 + size_t{len};  // an unknown chunk with a printable id is skipped, as the spec asks
  }

  const TempoMap tempo = smpte_map ? *smpte_map : TempoMap(file.division, std::move(parsed.tempos));
  const uint64_t end_tick = *std::max_element(parsed.track_end_ticks.begin(), parsed.track_end_ticks.end());
  file.duration_s = tempo.seconds(end_tick);

  std::stable_sort(parsed.sustain.begin(), parsed.sustain.end(), [](const RawSustain& a, const RawSustain& b) {
    return std::tie(a.tick, a.track, a.order) < std::tie(b.tick, b.track, b.order);
  });
  std::sort(parsed.notes.begin(), parsed.notes.end(), [](const RawNote& a, const RawNote& b) {
    return std::tie(a.on_tick, a.track, a.channel, a.pitch, a.off_tick, a.order) <
           std::tie(b.on_tick, b.track, b.channel, b.pitch, b.off_tick, b.order);
  });
  const std::vector<uint64_t> sustained = sustained_offsets(parsed.notes, parsed.sustain, end_tick);

  file.notes.reserve(parsed.notes.size());
  for (size_t i = 0; i < parsed.notes.size(); ++i) {
    const RawNote& n = parsed.notes[i];
    MidiNote note;
    note.pitch = n.pitch;
    note.velocity = n.velocity;
    note.onset_s = tempo.seconds(n.on_tick);
    note.offset_s = tempo.seconds(n.off_tick);
    note.offset_sustained_s = tempo.seconds(sustained[i]);
    note.channel = n.channel;
    note.track = n.track;
    file.notes.push_back(note);
  }
  file.sustain.reserve(parsed.sustain.size());
  for (const RawSustain& s : parsed.sustain) file.sustain.push_back({tempo.seconds(s.tick), s.value});
  return file;
}

Result<MidiFile> read_midi_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return invalid_argument(path + ": is a directory, not a MIDI file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    const int err = errno;
    const std::string msg = path + ": cannot open: " + std::strerror(err);
    return err == ENOENT ? not_found(msg) : invalid_argument(msg);
  }
  std::vector<uint8_t> bytes;
  uint8_t buf[65536];
  bool too_big = false;
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
    if (bytes.size() + n > kMaxFileBytes) {
      too_big = true;
      break;
    }
    bytes.insert(bytes.end(), buf, buf + n);
  }
  const bool read_error = std::ferror(f) != 0;
  std::fclose(f);
  if (too_big)
    return invalid_argument(path + ": larger than " + std::to_string(kMaxFileBytes >> 20) +
                            " MiB, too large for a MIDI file");
  if (read_error) return invalid_argument(path + ": read error");
  return parse_midi(bytes, path);
}

Result<Song> song_from_midi(const MidiFile& midi, const std::string& path, double stretch) {
  if (!std::isfinite(stretch) || stretch <= 0)
    return invalid_argument(path + ": stretch " + std::to_string(stretch) + " must be a finite number > 0");
  if (midi.notes.empty())
    return invalid_argument(path + ": the file has no notes (" + std::to_string(midi.num_tracks) +
                            " tracks read); there is nothing to play");
  for (size_t i = 0; i < midi.notes.size(); ++i) {
    const MidiNote& n = midi.notes[i];
    if (n.pitch < 21 || n.pitch > 108) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    ": note %zu (pitch %d) at %.6f s in track %d, channel %d, is outside the piano's 88 keys "
                    "(pitch 21 = A0 .. 108 = C8); transpose or remove it",
                    i, n.pitch, n.onset_s, n.track, n.channel);
      return invalid_argument(path + buf);
    }
  }
  Song song;
  const std::filesystem::path p(path);
  song.title = p.stem().string();
  song.source = p.filename().string();
  song.notes.reserve(midi.notes.size());
  for (const MidiNote& n : midi.notes) song.notes.push_back({n.pitch, n.velocity, n.onset_s, n.offset_s});
  song.sustain = midi.sustain;
  song.stretch = stretch;
  song.song_id = song_content_id(song);
  return song;
}

Result<Song> load_song(const std::string& path, double stretch) {
  auto midi = read_midi_file(path);
  if (!midi.ok()) return midi.status();
  return song_from_midi(*midi, path, stretch);
}

}  // namespace pianola::music
