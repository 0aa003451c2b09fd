#include "common/music/builtin.h"

#include <cmath>
#include <cstdio>
#include <initializer_list>

#include "common/hash.h"

namespace pianola::music {
namespace {

uint64_t micros(double s) { return static_cast<uint64_t>(std::llround(s * 1e6)); }

// Writes notes of `beats` each (0.5 s per beat: 120 bpm) one after another, a chord per entry.
struct Writer {
  Song song;
  double t = 0;
  void chord(std::initializer_list<int> pitches, double beats, uint8_t velocity = 80) {
    const double d = beats * 0.5;
    for (int p : pitches) {
      song.notes.push_back(Note{static_cast<uint8_t>(p), velocity, t, t + d * 0.95});
    }
    t += d;
  }
  void pedal(bool down) { song.sustain.push_back(SustainEvent{t, static_cast<uint8_t>(down ? 127 : 0)}); }
};

Song finish(Writer w, const std::string& name, double stretch) {
  w.song.title = name;
  w.song.source = "builtin:" + name;
  w.song.stretch = stretch;
  w.song.song_id = song_content_id(w.song);
  return std::move(w.song);
}

}  // namespace

std::string song_content_id(const Song& song) {
  Fnv1a64 h;
  h.add_u64(song.notes.size());
  for (const auto& n : song.notes) {
    h.add_u64(n.pitch);
    h.add_u64(n.velocity);
    h.add_u64(micros(n.onset_s));
    h.add_u64(micros(n.offset_s));
  }
  h.add_u64(song.sustain.size());
  for (const auto& e : song.sustain) {
    h.add_u64(micros(e.time_s));
    h.add_u64(e.value);
  }
  h.add_u64(micros(song.stretch));
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h.value()));
  return buf;
}

std::vector<Song> builtin_songs(double stretch) {
  std::vector<Song> songs;
  {
    Writer w;  // one held middle C: the smallest real task
    w.chord({60}, 2);
    songs.push_back(finish(w, "middle_c", stretch));
  }
  {
    Writer w;  // C major scale up and down, right hand
    for (int p : {60, 62, 64, 65, 67, 69, 71, 72, 71, 69, 67, 65, 64, 62, 60}) w.chord({p}, 1);
    songs.push_back(finish(w, "c_major_scale_right", stretch));
  }
  {
    Writer w;  // the same scale in both hands, an octave apart
    for (int p : {48, 50, 52, 53, 55, 57, 59, 60, 59, 57, 55, 53, 52, 50, 48}) w.chord({p, p + 12}, 1);
    songs.push_back(finish(w, "c_major_scale_two_hands", stretch));
  }
  {
    Writer w;  // I-IV-V-I in C with the pedal changed on every chord
    for (auto chord :
         {std::initializer_list<int>{48, 60, 64, 67}, {53, 60, 65, 69}, {55, 59, 62, 67}, {48, 60, 64, 72}}) {
      w.pedal(true);
      w.chord(chord, 2);
      w.pedal(false);
    }
    songs.push_back(finish(w, "chord_progression", stretch));
  }
  {
    Writer w;  // Twinkle, Twinkle, Little Star (traditional): melody with left-hand roots
    const int melody[] = {60, 60, 67, 67, 69, 69, 67, 65, 65, 64, 64, 62, 62, 60};
    const int bass[] = {48, 48, 52, 52, 53, 53, 52, 50, 50, 48, 48, 43, 43, 48};
    for (int i = 0; i < 14; ++i) w.chord({bass[i], melody[i]}, (i == 6 || i == 13) ? 2 : 1);
    songs.push_back(finish(w, "twinkle", stretch));
  }
  return songs;
}

std::optional<Song> find_builtin_song(const std::string& name, double stretch) {
  for (auto& s : builtin_songs(stretch))
    if (s.title == name) return s;
  return std::nullopt;
}

}  // namespace pianola::music
