// The song blob: a whole pianola::Song as the songs.data column stores it.
// Layout (host byte order, which every supported host shares: little-endian): magic "PSNG1", then
// strings as u32 length + bytes, counts as u32, doubles as 8 bytes.
#include <cstring>

#include "scheduler/store_internal.h"

namespace pianola::scheduler::store_internal {
namespace {

constexpr char kSongMagic[] = "PSNG1";

void put_raw(std::string& out, const void* p, size_t n) { out.append(static_cast<const char*>(p), n); }
template <class T>
void put(std::string& out, T v) {
  put_raw(out, &v, sizeof v);
}
void put_str(std::string& out, const std::string& s) {
  put(out, static_cast<uint32_t>(s.size()));
  out += s;
}

class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  template <class T>
  bool get(T& v) {
    if (data_.size() - pos_ < sizeof v) return false;
    std::memcpy(&v, data_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return true;
  }
  bool get_str(std::string& s) {
    uint32_t n = 0;
    if (!get(n) || data_.size() - pos_ < n) return false;
    s.assign(data_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool get_magic() {
    constexpr size_t n = sizeof kSongMagic - 1;
    if (data_.substr(0, n) != std::string_view(kSongMagic, n)) return false;
    pos_ = n;
    return true;
  }
  bool done() const { return pos_ == data_.size(); }

 private:
  std::string_view data_;
  size_t pos_ = 0;
};

}  // namespace

std::string encode_song(const Song& s) {
  std::string out(kSongMagic, sizeof kSongMagic - 1);
  put_str(out, s.song_id);
  put_str(out, s.title);
  put_str(out, s.source);
  put(out, static_cast<uint32_t>(s.notes.size()));
  for (const Note& n : s.notes) {
    put(out, n.pitch);
    put(out, n.velocity);
    put(out, n.onset_s);
    put(out, n.offset_s);
  }
  put(out, static_cast<uint32_t>(s.sustain.size()));
  for (const SustainEvent& e : s.sustain) {
    put(out, e.time_s);
    put(out, e.value);
  }
  put(out, s.stretch);
  return out;
}

std::optional<Song> decode_song(std::string_view data) {
  Reader r(data);
  Song s;
  uint32_t count = 0;
  if (!r.get_magic() || !r.get_str(s.song_id) || !r.get_str(s.title) || !r.get_str(s.source) || !r.get(count))
    return std::nullopt;
  if (count > data.size()) return std::nullopt;  // each note takes bytes: a bound before resize
  s.notes.resize(count);
  for (Note& n : s.notes)
    if (!r.get(n.pitch) || !r.get(n.velocity) || !r.get(n.onset_s) || !r.get(n.offset_s)) return std::nullopt;
  if (!r.get(count) || count > data.size()) return std::nullopt;
  s.sustain.resize(count);
  for (SustainEvent& e : s.sustain)
    if (!r.get(e.time_s) || !r.get(e.value)) return std::nullopt;
  if (!r.get(s.stretch) || !r.done()) return std::nullopt;
  return s;
}

}  // namespace pianola::scheduler::store_internal
