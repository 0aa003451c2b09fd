// Tests of common/music: the MIDI reader against the corpus CSVs and against python3-mido, bad
// input, never crashing on damaged files, note trajectories, clips, goal windows and
// `pianola song inspect` as a real process.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdlib.h>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

#include "common/music/midi.h"
#include "common/music/trajectory.h"

namespace pianola::music {
namespace {

namespace fs = std::filesystem;

const fs::path kMusicDir = fs::path(PIANOLA_SHARED_DIR) / "music";
const fs::path kSynthDir = kMusicDir / "synthetic";

std::vector<uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) {
    ADD_FAILURE() << "cannot read " << p << ": these tests need the shared corpus (../shared/music beside the "
                  << "repository, or configure with -DPIANOLA_SHARED_DIR=DIR)";
    return {};
  }
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<fs::path> files_with(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ext) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> all_midi_files() {
  auto out = files_with(kMusicDir, ".mid");
  for (auto& p : files_with(kSynthDir, ".mid")) out.push_back(p);
  return out;
}

// A private temporary directory, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "pianola_music_test_XXXXXX").string();
    PIANOLA_CHECK(::mkdtemp(tmpl.data()) != nullptr);
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  fs::path file(const std::string& name, const std::vector<uint8_t>& bytes) const {
    std::ofstream out(path_ / name, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// ---- a small SMF writer for hand-built files --------------------------------------------------

void put_vlq(std::vector<uint8_t>& out, uint32_t v) {
  uint8_t buf[5];
  int n = 0;
  buf[n++] = v & 0x7F;
  while (v >>= 7) buf[n++] = static_cast<uint8_t>(0x80 | (v & 0x7F));
  while (n > 0) out.push_back(buf[--n]);
}

void put_be(std::vector<uint8_t>& out, uint32_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

std::vector<uint8_t> header(int format, int tracks, int division) {
  std::vector<uint8_t> out = {'M', 'T', 'h', 'd'};
  put_be(out, 6, 4);
  put_be(out, static_cast<uint32_t>(format), 2);
  put_be(out, static_cast<uint32_t>(tracks), 2);
  put_be(out, static_cast<uint32_t>(division), 2);
  return out;
}

// Events of one track: each is delta ticks + raw bytes.
struct TrackBuilder {
  std::vector<uint8_t> data;
  TrackBuilder& ev(uint32_t delta, std::initializer_list<uint8_t> bytes) {
    put_vlq(data, delta);
    data.insert(data.end(), bytes);
    return *this;
  }
  TrackBuilder& tempo(uint32_t delta, uint32_t us) {
    return ev(delta, {0xFF, 0x51, 0x03, static_cast<uint8_t>(us >> 16), static_cast<uint8_t>(us >> 8),
                      static_cast<uint8_t>(us)});
  }
  TrackBuilder& end(uint32_t delta = 0) { return ev(delta, {0xFF, 0x2F, 0x00}); }
  void append_to(std::vector<uint8_t>& file) const {
    file.insert(file.end(), {'M', 'T', 'r', 'k'});
    put_be(file, static_cast<uint32_t>(data.size()), 4);
    file.insert(file.end(), data.begin(), data.end());
  }
};

std::vector<uint8_t> smf(int format, int division, const std::vector<TrackBuilder>& tracks) {
  auto out = header(format, static_cast<int>(tracks.size()), division);
  for (const auto& t : tracks) t.append_to(out);
  return out;
}

// ---- the reader against the corpus CSVs ---------------------------------------------------------

struct CsvNote {
  double onset, offset, sustained;
  int pitch, velocity, channel, track;
};

std::vector<CsvNote> read_csv(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "onset_s,offset_s,pitch,velocity,channel,track,offset_sustained_s");
  std::vector<CsvNote> out;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    CsvNote n{};
    EXPECT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%d,%d,%d,%d,%lf", &n.onset, &n.offset, &n.pitch, &n.velocity,
                          &n.channel, &n.track, &n.sustained),
              7)
        << line;
    out.push_back(n);
  }
  return out;
}

// The CSVs of two synthetic files were computed from the generator's nominal bpm (72 and 90), but
// an SMF stores the tempo as whole microseconds per quarter note (833333 and 666667, both 0.33 us
// off). The files' own times, which mido, pretty_midi and pianola compute, therefore drift from
// these CSVs by up to 0.33/666667 = 5e-7 of the elapsed time (5 us at 12.5 s). For them the time
// tolerance is 1e-6 s + 1e-6 * t; every other file and column is compared exactly (to the CSV's
// 6 decimals).
double csv_time_tolerance(const fs::path& midi, double t) {
  const std::string stem = midi.stem().string();
  const bool nominal_bpm = stem == "two_hands_sustain_format1" || stem == "scale_tempo_changes_format1";
  return 1e-6 + (nominal_bpm ? 1e-6 * t : 0.0);
}

TEST(MusicMidi, MatchesEverySyntheticCsv) {
  const auto mids = files_with(kSynthDir, ".mid");
  ASSERT_EQ(mids.size(), 5u);
  for (const auto& mid : mids) {
    SCOPED_TRACE(mid.string());
    auto csv = read_csv(fs::path(mid).replace_extension(".csv"));
    auto file = read_midi_file(mid.string());
    ASSERT_TRUE(file.ok()) << file.status().message();
    ASSERT_EQ(file->notes.size(), csv.size());
    for (size_t i = 0; i < csv.size(); ++i) {
      SCOPED_TRACE("note " + std::to_string(i));
      const MidiNote& got = file->notes[i];
      const CsvNote& want = csv[i];
      EXPECT_NEAR(got.onset_s, want.onset, csv_time_tolerance(mid, want.onset));
      EXPECT_NEAR(got.offset_s, want.offset, csv_time_tolerance(mid, want.offset));
      EXPECT_NEAR(got.offset_sustained_s, want.sustained, csv_time_tolerance(mid, want.sustained));
      EXPECT_EQ(got.pitch, want.pitch);
      EXPECT_EQ(got.velocity, want.velocity);
      EXPECT_EQ(got.channel, want.channel);
      EXPECT_EQ(got.track, want.track);
    }
  }
}

TEST(MusicMidi, SyntheticHeadersAndSustain) {
  auto f = read_midi_file((kSynthDir / "two_hands_sustain_format1.mid").string());
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->format, 1);
  EXPECT_EQ(f->num_tracks, 3);
  EXPECT_EQ(f->division, 480);
  EXPECT_EQ(f->smpte_fps, 0);
  ASSERT_EQ(f->sustain.size(), 16u);
  // RH pedal down 10 ticks after the first note, at 833333 us per 480 ticks.
  EXPECT_NEAR(f->sustain[0].time_s, 10 * 833333e-6 / 480, 1e-12);
  EXPECT_EQ(f->sustain[0].value, 127);
  for (size_t i = 1; i < f->sustain.size(); ++i) EXPECT_LE(f->sustain[i - 1].time_s, f->sustain[i].time_s);
  EXPECT_NEAR(f->duration_s, 7200 * 833333e-6 / 480, 1e-9);

  auto e = read_midi_file((kSynthDir / "edge_cases_format0.mid").string());
  ASSERT_TRUE(e.ok()) << e.status().message();
  EXPECT_EQ(e->format, 0);
  EXPECT_EQ(e->num_tracks, 1);
  EXPECT_EQ(e->division, 240);
  EXPECT_TRUE(e->sustain.empty());
}

// ---- the reader against python3-mido -------------------------------------------------------------

// Computes every note and CC64 event with mido (Debian python3-mido 1.2.10) independently of
// pianola: mido's own parser and tick2second per tempo segment, tempo events of all tracks merged,
// FIFO pairing per (track, channel, pitch), notes still on end at their track's last message.
// Notes are printed in pianola's order, (onset tick, track, channel, pitch, offset tick).
constexpr const char* kMidoScript = R"PY(
import sys
import mido

def seconds_fn(mid):
    tpb = mid.ticks_per_beat
    tempos = []
    for ti, track in enumerate(mid.tracks):
        tick = 0
        for msg in track:
            tick += msg.time
            if msg.type == 'set_tempo':
                tempos.append((tick, ti, len(tempos), msg.tempo))
    tempos.sort(key=lambda t: (t[0], t[1], t[2]))
    segs = [(0, 0.0, 500000)]
    for tick, _, _, tempo in tempos:
        t0, s0, tp0 = segs[-1]
        if tick == t0:
            segs[-1] = (t0, s0, tempo)
        else:
            segs.append((tick, s0 + mido.tick2second(tick - t0, tpb, tp0), tempo))
    def seconds(tick):
        seg = segs[0]
        for s in segs:
            if s[0] <= tick:
                seg = s
        return seg[1] + mido.tick2second(tick - seg[0], tpb, seg[2])
    return seconds

for path in sys.argv[1:]:
    mid = mido.MidiFile(path)
    sec = seconds_fn(mid)
    notes, ccs = [], []
    for ti, track in enumerate(mid.tracks):
        tick = 0
        pending = {}
        for order, msg in enumerate(track):
            tick += msg.time
            if msg.type == 'note_on' and msg.velocity > 0:
                pending.setdefault((msg.channel, msg.note), []).append((tick, order, msg.velocity))
            elif msg.type in ('note_on', 'note_off'):
                q = pending.get((msg.channel, msg.note))
                if q:
                    on, on_order, vel = q.pop(0)
                    notes.append((on, ti, msg.channel, msg.note, tick, on_order, vel))
            elif msg.type == 'control_change' and msg.control == 64:
                ccs.append((tick, ti, order, msg.value))
        for (ch, pitch), q in pending.items():
            for on, on_order, vel in q:
                notes.append((on, ti, ch, pitch, tick, on_order, vel))
    notes.sort()
    ccs.sort()
    print('file', path, mid.type, len(mid.tracks), mid.ticks_per_beat, len(notes), len(ccs))
    for on, ti, ch, pitch, off, _, vel in notes:
        print('note %r %r %d %d %d %d' % (sec(on), sec(off), pitch, vel, ch, ti))
    for tick, ti, order, value in ccs:
        print('cc64 %r %d' % (sec(tick), value))
)PY";

struct CommandResult {
  int exit_code = -1;
  std::string out;
};

// Runs `command` through the shell, returns its exit code and stdout.
CommandResult run_command(const std::string& command) {
  CommandResult r;
  FILE* p = ::popen(command.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

TEST(MusicMidi, AgreesWithMidoOnEveryCorpusFile) {
  if (run_command("/usr/bin/python3 -c 'import mido' 2>/dev/null").exit_code != 0)
    GTEST_SKIP() << "/usr/bin/python3 cannot import mido (Debian python3-mido)";
  TempDir tmp;
  const fs::path script = tmp.path() / "mido_notes.py";
  std::ofstream(script) << kMidoScript;
  const auto files = all_midi_files();
  ASSERT_GE(files.size(), 39u);
  std::string cmd = "/usr/bin/python3 " + quoted(script.string());
  for (const auto& f : files) cmd += " " + quoted(f.string());
  const CommandResult r = run_command(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.out;

  std::istringstream in(r.out);
  std::string word;
  size_t files_checked = 0, notes_checked = 0;
  while (in >> word) {
    ASSERT_EQ(word, "file");
    std::string path;
    int format = 0, tracks = 0, tpb = 0;
    size_t num_notes = 0, num_cc = 0;
    in >> path >> format >> tracks >> tpb >> num_notes >> num_cc;
    SCOPED_TRACE(path);
    auto got = read_midi_file(path);
    ASSERT_TRUE(got.ok()) << got.status().message();
    EXPECT_EQ(got->format, format);
    EXPECT_EQ(got->num_tracks, tracks);
    EXPECT_EQ(got->division, tpb);
    EXPECT_EQ(got->notes.size(), num_notes);
    EXPECT_EQ(got->sustain.size(), num_cc);
    for (size_t i = 0; i < num_notes; ++i) {
      std::string tag;
      double on = 0, off = 0;
      int pitch = 0, vel = 0, ch = 0, ti = 0;
      in >> tag >> on >> off >> pitch >> vel >> ch >> ti;
      ASSERT_EQ(tag, "note");
      if (i >= got->notes.size()) continue;
      const MidiNote& n = got->notes[i];
      // Both sides add floating-point products of the same exact integers: ~1e-12 apart.
      ASSERT_NEAR(n.onset_s, on, 1e-6) << "note " << i;
      ASSERT_NEAR(n.offset_s, off, 1e-6) << "note " << i;
      ASSERT_EQ(n.pitch, pitch) << "note " << i;
      ASSERT_EQ(n.velocity, vel) << "note " << i;
      ASSERT_EQ(n.channel, ch) << "note " << i;
      ASSERT_EQ(n.track, ti) << "note " << i;
      ++notes_checked;
    }
    for (size_t i = 0; i < num_cc; ++i) {
      std::string tag;
      double t = 0;
      int value = 0;
      in >> tag >> t >> value;
      ASSERT_EQ(tag, "cc64");
      if (i >= got->sustain.size()) continue;
      EXPECT_NEAR(got->sustain[i].time_s, t, 1e-6) << "cc64 " << i;
      EXPECT_EQ(got->sustain[i].value, value) << "cc64 " << i;
    }
    ++files_checked;
  }
  EXPECT_EQ(files_checked, files.size());
  EXPECT_GT(notes_checked, 20000u);  // 23883 in the corpus of 2024
}

// ---- hand-built files: features and errors -------------------------------------------------------

TEST(MusicMidi, Format1TempoInAnyTrackAppliesToAll) {
  TrackBuilder t0, t1, t2;
  t0.end();
  t1.ev(0, {0x90, 60, 100}).ev(96, {0x80, 60, 0}).ev(96, {0x90, 62, 90}).ev(96, {0x80, 62, 0}).end();
  t2.tempo(192, 1000000).end();  // 60 bpm from tick 192, in the last track
  auto f = parse_midi(smf(1, 96, {t0, t1, t2}), "tempo.mid");
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_EQ(f->notes.size(), 2u);
  EXPECT_DOUBLE_EQ(f->notes[0].onset_s, 0.0);
  EXPECT_DOUBLE_EQ(f->notes[0].offset_s, 0.5);
  EXPECT_DOUBLE_EQ(f->notes[1].onset_s, 1.0);
  EXPECT_DOUBLE_EQ(f->notes[1].offset_s, 2.0);
  EXPECT_EQ(f->notes[1].track, 1);
}

TEST(MusicMidi, SmpteDivisionIgnoresTempo) {
  TrackBuilder t;
  // 25 fps x 40 ticks per frame = 1000 ticks per second.
  t.tempo(0, 250000).ev(500, {0x90, 60, 64}).ev(1000, {0x80, 60, 0}).end();
  const uint16_t division = static_cast<uint16_t>((static_cast<uint8_t>(-25) << 8) | 40);
  auto f = parse_midi(smf(0, division, {t}), "smpte.mid");
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->smpte_fps, 25);
  EXPECT_EQ(f->division, 40);
  ASSERT_EQ(f->notes.size(), 1u);
  EXPECT_DOUBLE_EQ(f->notes[0].onset_s, 0.5);
  EXPECT_DOUBLE_EQ(f->notes[0].offset_s, 1.5);
}

TEST(MusicMidi, FifoPairingRunningStatusAndNotesOpenAtTrackEnd) {
  TrackBuilder t;
  // Two overlapping C4s (running status, velocity-0 offs), then a D4 never released.
  t.ev(0, {0x90, 60, 100}).ev(100, {60, 50}).ev(100, {60, 0}).ev(100, {60, 0});
  t.ev(0, {62, 70}).ev(240, {0xFF, 0x2F, 0x00});
  auto f = parse_midi(smf(0, 480, {t}), "fifo.mid");  // 120 bpm default: 1/960 s per tick
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_EQ(f->notes.size(), 3u);
  const double tick = 0.5 / 480;
  EXPECT_EQ(f->notes[0].velocity, 100);  // first in, first out
  EXPECT_DOUBLE_EQ(f->notes[0].offset_s, 200 * tick);
  EXPECT_EQ(f->notes[1].velocity, 50);
  EXPECT_DOUBLE_EQ(f->notes[1].onset_s, 100 * tick);
  EXPECT_DOUBLE_EQ(f->notes[1].offset_s, 300 * tick);
  EXPECT_EQ(f->notes[2].pitch, 62);
  EXPECT_DOUBLE_EQ(f->notes[2].offset_s, 540 * tick);  // the End of Track
  EXPECT_DOUBLE_EQ(f->duration_s, 540 * tick);
}

TEST(MusicMidi, SustainedOffsetStopsAtPedalUpOrNextOnset) {
  TrackBuilder t;
  t.ev(0, {0xB0, 64, 127});                            // pedal down at 0
  t.ev(0, {0x90, 60, 80}).ev(100, {0x80, 60, 0});      // C4 0..100: sustained until its re-strike at 200
  t.ev(100, {0x90, 60, 80}).ev(100, {0x80, 60, 0});    // C4 200..300: sustained to the pedal up at 500
  t.ev(0, {0x90, 64, 80}).ev(200, {0x80, 64, 0});      // E4 300..500: released as the pedal lifts
  t.ev(0, {0xB0, 64, 0});                              // pedal up at 500 (after E4's note-off in the file)
  t.ev(0, {0x90, 67, 80}).ev(100, {0x80, 67, 0});      // G4 500..600: the pedal goes down at its release
  t.ev(0, {0xB0, 64, 100});                            // and is never lifted
  t.ev(0, {0x90, 69, 80}).ev(50, {0x80, 69, 0});       // A4 600..650
  t.end(50);                                           // the file ends at 700
  auto f = parse_midi(smf(0, 500, {t}), "pedal.mid");  // 120 bpm, 500 ticks per quarter: 1 ms per tick
  ASSERT_TRUE(f.ok()) << f.status().message();
  ASSERT_EQ(f->notes.size(), 5u);
  EXPECT_NEAR(f->notes[0].offset_sustained_s, 0.2, 1e-12);
  EXPECT_NEAR(f->notes[1].offset_sustained_s, 0.5, 1e-12);
  // Pedal events at the note-off's tick count as before it (note_seq processes them first).
  EXPECT_NEAR(f->notes[2].offset_s, 0.5, 1e-12);
  EXPECT_NEAR(f->notes[2].offset_sustained_s, 0.5, 1e-12);
  EXPECT_NEAR(f->notes[3].offset_sustained_s, 0.7, 1e-12);
  EXPECT_NEAR(f->notes[4].offset_sustained_s, 0.7, 1e-12);
  EXPECT_NEAR(f->notes[4].offset_s, 0.65, 1e-12);
  EXPECT_EQ(f->sustain.size(), 3u);
}

TEST(MusicMidi, SkipsUnknownChunksWithPrintableIds) {
  auto bytes = header(0, 1, 96);
  bytes.insert(bytes.end(), {'X', 'F', 'I', 'H', 0, 0, 0, 3, 1, 2, 3});
  TrackBuilder t;
  t.ev(0, {0x90, 60, 1}).ev(96, {0x80, 60, 0}).end();
  t.append_to(bytes);
  auto f = parse_midi(bytes, "alien.mid");
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->notes.size(), 1u);
}

// Expects parsing `bytes` to fail with `code` and a message that contains each of `parts`.
void expect_error(const std::vector<uint8_t>& bytes, ErrorCode code, const std::vector<std::string>& parts) {
  auto f = parse_midi(bytes, "bad.mid");
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), code) << f.status().message();
  for (const auto& p : parts) EXPECT_NE(f.status().message().find(p), std::string::npos) << f.status().message();
}

TEST(MusicMidi, BadInputGivesOneClearStatus) {
  const auto edge = read_bytes(kSynthDir / "edge_cases_format0.mid");
  ASSERT_EQ(edge.size(), 100u);
  // Truncated inside the track: the chunk's declared length runs past the end of the file.
  expect_error({edge.begin(), edge.begin() + 60}, ErrorCode::kCorrupt,
               {"bad.mid", "byte 18", "track chunk 0", "declares 78 bytes", "truncated"});
  expect_error({edge.begin(), edge.begin() + 10}, ErrorCode::kCorrupt, {"bad.mid", "header", "truncated"});
  expect_error({edge.begin(), edge.begin() + 14}, ErrorCode::kCorrupt, {"bad.mid", "byte 14", "0 of 1", "truncated"});
  expect_error({}, ErrorCode::kCorrupt, {"bad.mid", "empty"});
  std::vector<uint8_t> riff = {'R', 'I', 'F', 'F', 0, 0, 0, 4, 'W', 'A', 'V', 'E', 0, 0};
  expect_error(riff, ErrorCode::kCorrupt, {"bad.mid", "byte 0", "not a Standard MIDI File", "'RIFF'"});
  expect_error(header(2, 1, 96), ErrorCode::kInvalidArgument, {"bad.mid", "format 2", "not supported"});
  expect_error(header(7, 1, 96), ErrorCode::kCorrupt, {"bad.mid", "byte 8", "format 7"});
  expect_error(header(0, 2, 96), ErrorCode::kCorrupt, {"format-0", "2"});
  expect_error(header(1, 0, 96), ErrorCode::kCorrupt, {"0 tracks"});
  expect_error(header(1, 1, 0), ErrorCode::kCorrupt, {"byte 12", "division"});
  {
    auto bad = header(0, 1, 0);
    bad[12] = static_cast<uint8_t>(-23);  // SMPTE -23 fps
    bad[13] = 40;
    expect_error(bad, ErrorCode::kCorrupt, {"byte 12", "SMPTE", "23 frames"});
  }
  {
    auto bad = edge;
    bad[14] = 0x01;  // "MTrk" -> "\x01Trk"
    expect_error(bad, ErrorCode::kCorrupt, {"byte 14", "bad chunk id", "0x01", "'MTrk'"});
  }
  {
    TrackBuilder t;
    t.data = {0x8F, 0xFF, 0xFF, 0xFF, 0x7F, 0x90, 60, 1};
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"track 0", "byte 22", "longer than 4 bytes"});
  }
  {
    TrackBuilder t;  // running status after a meta event: the spec says meta events cancel it
    t.ev(0, {0x90, 60, 1}).ev(0, {0xFF, 0x01, 0x01, 'x'}).ev(10, {60, 0}).end();
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"track 0", "byte 32", "running status"});
  }
  {
    TrackBuilder t;
    t.ev(0, {0x90, 60, 1}).ev(10, {0x80, 60});  // ends inside the note-off
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"track 0", "runs past the end of the track chunk"});
  }
  {
    TrackBuilder t;
    t.ev(0, {0xFF, 0x51, 0x02, 0x07, 0xA1}).end();
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"Set Tempo", "must be 3"});
  }
  {
    TrackBuilder t;
    t.ev(0, {0xF3, 0x01}).end();
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"0xF3", "not allowed"});
  }
  {
    TrackBuilder t;
    t.ev(0, {0x90, 0x80, 1}).end();
    expect_error(smf(0, 96, {t}), ErrorCode::kCorrupt, {"data byte 0x80", "top bit"});
  }
}

TEST(MusicMidi, MissingFileIsNotFound) {
  auto f = read_midi_file("/nonexistent/dir/song.mid");
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(f.status().message().find("/nonexistent/dir/song.mid"), std::string::npos);
  auto d = read_midi_file(kSynthDir.string());
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("directory"), std::string::npos);
}

void check_sane(const MidiFile& f) {
  for (const auto& n : f.notes) {
    ASSERT_TRUE(std::isfinite(n.onset_s) && n.onset_s >= 0);
    ASSERT_LE(n.onset_s, n.offset_s);
    ASSERT_LE(n.offset_s, n.offset_sustained_s);
    ASSERT_LE(n.offset_sustained_s, f.duration_s + 1e-9);
    ASSERT_LT(n.channel, 16);
    ASSERT_LT(n.pitch, 128);
    ASSERT_LT(n.track, f.num_tracks);
  }
  for (size_t i = 1; i < f.notes.size(); ++i) ASSERT_LE(f.notes[i - 1].onset_s, f.notes[i].onset_s);
}

// Damaged copies of real files: every prefix of the small ones, random cuts, flipped bytes, data
// bytes changed to other data bytes, inserted and deleted bytes. Each must give a sane result or
// a Status naming the file, never crash (the ASan preset runs this too).
TEST(MusicMidi, NeverCrashesOnDamagedFiles) {
  std::mt19937_64 rng(20240531);
  size_t ok = 0, failed = 0;
  auto check = [&](const std::vector<uint8_t>& bytes) {
    auto f = parse_midi(bytes, "damaged.mid");
    if (f.ok()) {
      ++ok;
      check_sane(*f);
      auto song = song_from_midi(*f, "damaged.mid", 1.25);
      if (song.ok()) {
        auto traj = make_trajectory(*song);
        if (traj.ok()) {
          EXPECT_GT(traj->num_steps(), 0);
        }
      }
    } else {
      ++failed;
      ASSERT_EQ(f.status().message().rfind("damaged.mid: ", 0), 0u) << f.status().message();
    }
  };
  for (const auto& path : all_midi_files()) {
    const auto orig = read_bytes(path);
    if (orig.size() <= 400)
      for (size_t n = 0; n <= orig.size(); ++n) check({orig.begin(), orig.begin() + static_cast<long>(n)});
    std::uniform_int_distribution<size_t> pos(0, orig.size() - 1);
    for (int i = 0; i < 40; ++i) {
      check({orig.begin(), orig.begin() + static_cast<long>(pos(rng))});
      auto flipped = orig;
      const int flips = 1 + static_cast<int>(rng() % 8);
      for (int k = 0; k < flips; ++k) flipped[pos(rng)] = static_cast<uint8_t>(rng());
      check(flipped);
      // Data bytes changed to other data bytes: mostly still valid files with odd notes and times.
      auto gentle = orig;
      for (int k = 0; k < 4; ++k) {
        const size_t at = pos(rng);
        if (at >= 22 && gentle[at] < 0x80) gentle[at] = static_cast<uint8_t>(rng() & 0x7F);
      }
      check(gentle);
      auto edited = orig;
      const size_t at = pos(rng);
      if (rng() % 2)
        edited.insert(edited.begin() + static_cast<long>(at), static_cast<uint8_t>(rng()));
      else
        edited.erase(edited.begin() + static_cast<long>(at));
      check(edited);
    }
  }
  // Random bytes behind a valid header and track chunk id.
  for (int i = 0; i < 2000; ++i) {
    auto bytes = header(static_cast<int>(rng() % 2), 1, 96);
    std::vector<uint8_t> body(rng() % 200);
    for (auto& b : body) b = static_cast<uint8_t>(rng());
    TrackBuilder t;
    t.data = body;
    t.append_to(bytes);
    check(bytes);
  }
  RecordProperty("parsed", static_cast<int>(ok));
  RecordProperty("rejected", static_cast<int>(failed));
  EXPECT_GT(ok, 100u);
  EXPECT_GT(failed, 100u);
}

// ---- songs -----------------------------------------------------------------------------------------

TEST(MusicSong, FromMidiFile) {
  const std::string path = (kSynthDir / "twinkle_rh_format0_running_status.mid").string();
  auto song = load_song(path, 1.25);
  ASSERT_TRUE(song.ok()) << song.status().message();
  EXPECT_EQ(song->title, "twinkle_rh_format0_running_status");
  EXPECT_EQ(song->source, "twinkle_rh_format0_running_status.mid");
  EXPECT_EQ(song->notes.size(), 42u);
  EXPECT_DOUBLE_EQ(song->stretch, 1.25);
  EXPECT_NEAR(song->notes[1].onset_s, 0.6, 1e-12);  // file time: the stretch is applied later
  ASSERT_EQ(song->song_id.size(), 16u);
  EXPECT_EQ(song->song_id.find_first_not_of("0123456789abcdef"), std::string::npos);
  // Content-addressed: the same, stable; another stretch, another id.
  auto again = load_song(path, 1.25);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->song_id, song->song_id);
  auto slower = load_song(path, 1.5);
  ASSERT_TRUE(slower.ok());
  EXPECT_NE(slower->song_id, song->song_id);
  auto other = load_song((kSynthDir / "edge_cases_format0.mid").string(), 1.25);
  ASSERT_TRUE(other.ok());
  EXPECT_NE(other->song_id, song->song_id);
}

TEST(MusicSong, RejectsEmptySongsNotesOutOfRangeAndBadStretch) {
  TempDir tmp;
  TrackBuilder silent;
  silent.ev(0, {0xB0, 64, 127}).end(96);
  const auto empty_path = tmp.file("silent.mid", smf(0, 96, {silent}));
  auto empty = load_song(empty_path.string(), 1.25);
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(empty.status().message().find(empty_path.string()), std::string::npos);
  EXPECT_NE(empty.status().message().find("no notes"), std::string::npos);

  TrackBuilder t0, t1;
  t0.tempo(0, 1000000).end();
  t1.ev(0, {0x90, 60, 80}).ev(96, {0x80, 60, 0}).ev(0, {0x90, 110, 80}).ev(96, {0x80, 110, 0});
  t1.ev(0, {0x90, 10, 80}).ev(96, {0x80, 10, 0}).end();
  const auto high_path = tmp.file("high.mid", smf(1, 96, {t0, t1}));
  auto high = load_song(high_path.string(), 1.25);
  ASSERT_FALSE(high.ok());
  const std::string& m = high.status().message();
  EXPECT_NE(m.find(high_path.string()), std::string::npos) << m;
  EXPECT_NE(m.find("pitch 110"), std::string::npos) << m;  // the first offending note, not pitch 10
  EXPECT_NE(m.find("1.000000 s"), std::string::npos) << m;
  EXPECT_NE(m.find("track 1"), std::string::npos) << m;

  auto f = read_midi_file((kSynthDir / "edge_cases_format0.mid").string());
  ASSERT_TRUE(f.ok());
  for (double bad : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    auto s = song_from_midi(*f, "x.mid", bad);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.status().message().find("stretch"), std::string::npos);
  }
}

// ---- trajectories --------------------------------------------------------------------------------

Song make_song(std::vector<Note> notes, std::vector<SustainEvent> sustain = {}, double stretch = 1.0) {
  Song s;
  s.source = "test.mid";
  s.notes = std::move(notes);
  s.sustain = std::move(sustain);
  s.stretch = stretch;
  s.song_id = "test";
  return s;
}

bool key_on(const NoteTrajectory& t, int step, int pitch) {
  return t.step(step).keys[static_cast<size_t>(pitch - kLowestPitch)];
}

TEST(MusicTrajectory, ThreeStepSongHasFourSteps) {
  // RoboPianist's test: a song of 3 control steps is an episode of 4 (int(total * fps + 1)).
  for (double end : {0.15, 3 * 0.05}) {
    auto t = make_trajectory(make_song({{60, 80, 0.0, end}}));
    ASSERT_TRUE(t.ok()) << t.status().message();
    EXPECT_EQ(t->num_steps(), 4);
    EXPECT_TRUE(key_on(*t, 0, 60) && key_on(*t, 1, 60) && key_on(*t, 2, 60));
  }
}

TEST(MusicTrajectory, FramesOfOnsetsAndOffsets) {
  // [int(on * 20), ceil(off * 20)), at least one frame.
  auto t = make_trajectory(make_song({{60, 80, 0.0, 0.5}, {62, 80, 0.12, 0.13}, {64, 80, 0.3, 0.3}}));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_steps(), 11);
  for (int s = 0; s < 11; ++s) EXPECT_EQ(key_on(*t, s, 60), s < 10) << s;
  for (int s = 0; s < 11; ++s) EXPECT_EQ(key_on(*t, s, 62), s == 2) << s;  // 2.4 .. 2.6 -> frame 2
  for (int s = 0; s < 11; ++s) EXPECT_EQ(key_on(*t, s, 64), s == 6) << s;  // zero length: one frame
  EXPECT_EQ(t->step(10).keys.count(), 0u);
}

TEST(MusicTrajectory, RestrikeGap) {
  // Two C4s back to back: 0 .. 0.1 (frames 0, 1) and 0.1 .. 0.2 (frames 2, 3). Frame 2 is released.
  // An E4 held through its own re-strike 1 frame later: also released for that one frame.
  auto t =
      make_trajectory(make_song({{60, 80, 0.0, 0.1}, {60, 80, 0.1, 0.2}, {64, 80, 0.0, 0.2}, {64, 80, 0.05, 0.1}}));
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->num_steps(), 5);
  const bool c4[] = {true, true, false, true, false};
  const bool e4[] = {true, false, true, true, false};
  for (int s = 0; s < 5; ++s) {
    EXPECT_EQ(key_on(*t, s, 60), c4[s]) << s;
    EXPECT_EQ(key_on(*t, s, 64), e4[s]) << s;
  }
}

TEST(MusicTrajectory, SustainHoldsAndLaterEventsInAFrameOverwrite) {
  auto t = make_trajectory(make_song(
      {{60, 80, 0.0, 0.5}}, {{0.0, 127}, {0.01, 0}, {0.1, 100}, {0.31, 63}, {0.4, 64}, {0.42, 10}, {0.44, 80}}));
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->num_steps(), 11);
  // frame: 0 down then up (up wins), 2 down, 6 up, 8: down, up, down (down wins).
  const bool want[] = {false, false, true, true, true, true, false, false, true, true, true};
  for (int s = 0; s < 11; ++s) EXPECT_EQ(t->step(s).sustain, want[s]) << s;
}

TEST(MusicTrajectory, StretchThenTrim) {
  // Notes at 1.0 .. 1.25 and 1.25 .. 1.5 s, pedal down at 0.5 s (before the first note), up at
  // 1.375 s, down at 1.5 s. Stretch 2: 2.0 .. 2.5 .. 3.0, trimmed to start at 0: 0 .. 0.5 .. 1.0 s,
  // 21 steps.
  const Song song = make_song({{60, 80, 1.0, 1.25}, {62, 80, 1.25, 1.5}}, {{0.5, 127}, {1.375, 0}, {1.5, 127}}, 2.0);
  auto t = make_trajectory(song);
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->num_steps(), 21);
  for (int s = 0; s < 21; ++s) {
    EXPECT_EQ(key_on(*t, s, 60), s < 10) << s;
    EXPECT_EQ(key_on(*t, s, 62), s >= 10 && s < 20) << s;
    // The pedal state before the start holds from frame 0; up at 2.75 - 2.0 = 0.75 s = frame 15;
    // the event at the song's end (3.0 s) is dropped, as note_seq's extract_subsequence does.
    EXPECT_EQ(t->step(s).sustain, s < 15) << s;
  }
  TrajectoryOptions untrimmed;
  untrimmed.trim_silence = false;
  auto u = make_trajectory(song, untrimmed);
  ASSERT_TRUE(u.ok());
  ASSERT_EQ(u->num_steps(), 61);  // int(3.0 * 20 + 1)
  EXPECT_FALSE(u->step(19).sustain);
  EXPECT_TRUE(u->step(20).sustain);  // 0.5 * 2 = 1.0 s
  EXPECT_TRUE(u->step(54).sustain);
  EXPECT_FALSE(u->step(55).sustain);
  EXPECT_TRUE(u->step(60).sustain);  // 3.0 s, the last frame
  EXPECT_FALSE(key_on(*u, 39, 60));
  EXPECT_TRUE(key_on(*u, 40, 60));
  EXPECT_TRUE(key_on(*u, 49, 60));
  EXPECT_FALSE(key_on(*u, 50, 60));
}

TEST(MusicTrajectory, SameArithmeticOrderAsTheReference) {
  // (1.2 * 2 - 1.0 * 2) * 20 = 7.999999999999998 in doubles, so RoboPianist starts this note on
  // frame 7, not 8, and the song has int(15.999999999999996 + 1) = 16 steps, not 17.
  auto t = make_trajectory(make_song({{60, 80, 1.0, 1.2}, {62, 80, 1.2, 1.4}}, {}, 2.0));
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_steps(), 16);
  EXPECT_FALSE(key_on(*t, 6, 62));
  EXPECT_TRUE(key_on(*t, 7, 62));
  EXPECT_TRUE(key_on(*t, 7, 60));  // ceil(7.999999999999998) = 8: frames 0..7
  EXPECT_FALSE(key_on(*t, 8, 60));
}

TEST(MusicTrajectory, RejectsBadSongs) {
  auto none = make_trajectory(make_song({}));
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("test.mid"), std::string::npos);
  EXPECT_FALSE(make_trajectory(make_song({{20, 80, 0, 1}})).ok());
  EXPECT_FALSE(make_trajectory(make_song({{60, 80, 1, 0.5}})).ok());
  EXPECT_FALSE(make_trajectory(make_song({{60, 80, 0, 1}}, {}, 0.0)).ok());
  EXPECT_FALSE(make_trajectory(make_song({{60, 80, 0, 1e9}})).ok());  // too many steps
  TrajectoryOptions bad_dt;
  bad_dt.control_dt = 0;
  EXPECT_FALSE(make_trajectory(make_song({{60, 80, 0, 1}}), bad_dt).ok());
}

TEST(MusicTrajectory, CorpusSongsAtRp1mStretch) {
  // twinkle: last offset 28.725 s, first onset 0: int(28.725 * 1.25 * 20 + 1) = 719 steps.
  auto song = load_song((kSynthDir / "twinkle_rh_format0_running_status.mid").string(), 1.25);
  ASSERT_TRUE(song.ok());
  auto t = make_trajectory(*song);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->num_steps(), static_cast<int>(28.725 * 1.25 * 20 + 1));
  for (const auto& path : all_midi_files()) {
    auto s = load_song(path.string(), 1.25);
    ASSERT_TRUE(s.ok()) << s.status().message();
    auto tr = make_trajectory(*s);
    ASSERT_TRUE(tr.ok()) << tr.status().message();
    EXPECT_GT(tr->step(0).keys.count(), 0u) << path;  // trimmed: the first step sounds
  }
}

TEST(MusicClips, SplitIntoRp1mClips) {
  const NoteTrajectory t(std::vector<GoalStep>(1201));
  const auto clips = split_clips(t, "song");
  ASSERT_EQ(clips.size(), 3u);
  const uint32_t starts[] = {0, 550, 1100}, sizes[] = {550, 550, 101};
  for (uint32_t i = 0; i < 3; ++i) {
    EXPECT_EQ(clips[i].song_id, "song");
    EXPECT_EQ(clips[i].index, i);
    EXPECT_EQ(clips[i].start_step, starts[i]);
    EXPECT_EQ(clips[i].num_steps, sizes[i]);
  }
  EXPECT_EQ(split_clips(NoteTrajectory(std::vector<GoalStep>(550)), "s").size(), 1u);
  EXPECT_EQ(split_clips(NoteTrajectory(std::vector<GoalStep>(551)), "s").back().num_steps, 1u);
  EXPECT_TRUE(split_clips(NoteTrajectory(), "s").empty());
}

TEST(MusicClips, ClipTrajectorySlicesAndRejectsClipsThatDoNotFit) {
  std::vector<Note> notes;
  for (int i = 0; i < 60; ++i) notes.push_back({static_cast<uint8_t>(40 + i % 40), 80, i * 1.0, i * 1.0 + 0.5});
  Song song = make_song(notes);  // 59.5 s: 1191 steps
  auto full = make_trajectory(song);
  ASSERT_TRUE(full.ok());
  ASSERT_EQ(full->num_steps(), 1191);
  const auto clips = split_clips(*full, song.song_id);
  ASSERT_EQ(clips.size(), 3u);
  auto last = clip_trajectory(song, clips[2]);
  ASSERT_TRUE(last.ok()) << last.status().message();
  ASSERT_EQ(last->num_steps(), 91);
  for (int s = 0; s < 91; ++s) EXPECT_EQ(last->step(s).keys, full->step(1100 + s).keys);

  Clip past = clips[2];
  past.num_steps = 92;
  auto r = clip_trajectory(song, past);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("does not fit"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("1191"), std::string::npos) << r.status().message();
  Clip other = clips[0];
  other.song_id = "another";
  EXPECT_FALSE(clip_trajectory(song, other).ok());
  Clip empty = clips[0];
  empty.num_steps = 0;
  EXPECT_FALSE(clip_trajectory(song, empty).ok());
}

TEST(MusicGoalWindow, RowsKeysSustainAndZerosPastTheEnd) {
  std::vector<GoalStep> steps(5);
  for (int s = 0; s < 5; ++s) steps[static_cast<size_t>(s)].keys.set(static_cast<size_t>(s));
  steps[3].sustain = true;
  const NoteTrajectory t(steps);
  std::vector<float> out(kGoalDim, 7.0f);
  goal_window(t, 2, out);
  for (int row = 0; row < kGoalRows; ++row) {
    for (int col = 0; col < kGoalRowDim; ++col) {
      const float v = out[static_cast<size_t>(row * kGoalRowDim + col)];
      float want = 0;
      if (row < 3 && col == row + 2) want = 1;    // step 2 + row has key (2 + row)
      if (row == 1 && col == kNumKeys) want = 1;  // sustain of step 3
      EXPECT_EQ(v, want) << "row " << row << " col " << col;
    }
  }
  goal_window(t, 5, out);  // past the end: all zero
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](float v) { return v == 0.0f; }));
}

// ---- pianola song inspect ------------------------------------------------------------------------

struct InspectResult {
  int exit_code = -1;
  std::string out, err;
};

InspectResult inspect(const std::string& args) {
  TempDir tmp;
  const fs::path err = tmp.path() / "stderr";
  const CommandResult r = run_command(std::string(PIANOLA_BINARY) + " song " + args + " 2>" + quoted(err.string()));
  return {r.exit_code, r.out, read_text(err)};
}

TEST(MusicSongInspect, NotesCsvMatchesTheCorpusCsv) {
  for (const char* stem : {"edge_cases_format0", "twinkle_rh_format0_running_status", "late_first_tempo_format0"}) {
    const fs::path mid = kSynthDir / (std::string(stem) + ".mid");
    const auto r = inspect("inspect " + quoted(mid.string()) + " --notes-csv");
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.out, read_text(fs::path(mid).replace_extension(".csv"))) << stem;
  }
  // The two files whose CSV was computed from the nominal bpm agree within the documented drift.
  const fs::path mid = kSynthDir / "two_hands_sustain_format1.mid";
  TempDir tmp;
  const auto r = inspect("inspect " + quoted(mid.string()) + " --notes-csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ofstream(tmp.path() / "out.csv") << r.out;
  const auto got = read_csv(tmp.path() / "out.csv");
  const auto want = read_csv(fs::path(mid).replace_extension(".csv"));
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i].onset, want[i].onset, csv_time_tolerance(mid, want[i].onset));
    EXPECT_NEAR(got[i].sustained, want[i].sustained, csv_time_tolerance(mid, want[i].sustained));
    EXPECT_EQ(got[i].pitch, want[i].pitch);
    EXPECT_EQ(got[i].track, want[i].track);
  }
}

TEST(MusicSongInspect, SummaryAndJson) {
  const std::string mid = quoted((kSynthDir / "twinkle_rh_format0_running_status.mid").string());
  const auto text = inspect("inspect " + mid);
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("42"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("719 control steps"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("clips       2"), std::string::npos) << text.out;

  const auto json = inspect("inspect " + mid + " --json --stretch 1");
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const std::string& j = json.out;
  ASSERT_GE(j.size(), 3u);
  EXPECT_EQ(j.front(), '{');
  EXPECT_EQ(j.substr(j.size() - 2), "}\n");
  EXPECT_EQ(std::count(j.begin(), j.end(), '\n'), 1);
  EXPECT_EQ(std::count(j.begin(), j.end(), '"') % 2, 0);
  for (const char* part : {"\"format\":0", "\"tracks\":1", "\"division\":480", "\"notes\":42", "\"sustain_events\":0",
                           "\"steps\":575", "\"clips\":2", "\"last_clip_steps\":25", "\"stretch\":1,"})
    EXPECT_NE(j.find(part), std::string::npos) << part << " in " << j;
  auto song = load_song((kSynthDir / "twinkle_rh_format0_running_status.mid").string(), 1.0);
  ASSERT_TRUE(song.ok());
  EXPECT_NE(j.find("\"song_id\":\"" + song->song_id + "\""), std::string::npos) << j;
}

TEST(MusicSongInspect, ErrorsAndUsage) {
  TempDir tmp;
  const auto edge = read_bytes(kSynthDir / "edge_cases_format0.mid");
  ASSERT_GE(edge.size(), 60u);
  const fs::path broken = tmp.file("broken song.mid", {edge.begin(), edge.begin() + 60});
  const auto r = inspect("inspect " + quoted(broken.string()));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_EQ(r.err.rfind("pianola song: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find(broken.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;

  const auto missing = inspect("inspect /nonexistent/x.mid");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("/nonexistent/x.mid"), std::string::npos);

  EXPECT_EQ(inspect("").exit_code, 2);
  EXPECT_EQ(inspect("frobnicate x.mid").exit_code, 2);
  EXPECT_EQ(inspect("inspect").exit_code, 2);
  EXPECT_EQ(inspect("inspect x.mid --bogus").exit_code, 2);
  EXPECT_EQ(inspect("inspect x.mid --stretch 0").exit_code, 2);
  EXPECT_EQ(inspect("inspect x.mid --stretch abc").exit_code, 2);
  EXPECT_EQ(inspect("--help").exit_code, 0);
}

}  // namespace
}  // namespace pianola::music
