// common/plot: the canvas, the font, the PNG encoder (read back here by an independent decoder of
// stored deflate blocks, CRCs and Adler-32 recomputed bit by bit), CSV errors, the line chart, and
// `pianola plot` as a user runs it.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/plot/canvas.h"
#include "common/plot/chart.h"
#include "common/plot/csv.h"
#include "common/plot/font.h"
#include "common/plot/png.h"
#include "common/process.h"
#include "tests/common/fleet_helpers.h"

#ifdef PIANOLA_TEST_ZLIB
#include <zlib.h>
#endif

namespace pianola::plot {
namespace {

constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kRed{200, 0, 0};

// --- an independent PNG reader: the test's oracle ---

uint32_t be32(const std::vector<uint8_t>& b, size_t at) {
  return (uint32_t{b[at]} << 24) | (uint32_t{b[at + 1]} << 16) | (uint32_t{b[at + 2]} << 8) | b[at + 3];
}

// CRC-32 bit by bit (no table), as the PNG specification's sample code defines it.
uint32_t slow_crc(const uint8_t* p, size_t n) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1)));
  }
  return ~c;
}

uint32_t slow_adler(const std::vector<uint8_t>& data) {
  uint32_t a = 1, b = 0;
  for (const uint8_t x : data) {
    a = (a + x) % 65521;
    b = (b + a) % 65521;
  }
  return (b << 16) | a;
}

struct Chunk {
  std::string type;
  std::vector<uint8_t> data;
};

struct Decoded {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes a pixel
  Rgb at(int x, int y) const {
    const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

// Every chunk, each CRC checked; fails the test (and returns what it has) on a bad structure.
std::vector<Chunk> read_chunks(const std::vector<uint8_t>& png) {
  const std::vector<uint8_t> signature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<Chunk> chunks;
  EXPECT_GE(png.size(), 8u);
  if (png.size() < 8) return chunks;
  EXPECT_EQ(std::vector<uint8_t>(png.begin(), png.begin() + 8), signature);
  size_t at = 8;
  while (at < png.size()) {
    EXPECT_LE(at + 12, png.size()) << "a chunk header runs past the end";
    if (at + 12 > png.size()) break;
    const uint32_t n = be32(png, at);
    EXPECT_LE(at + 12 + n, png.size()) << "a chunk runs past the end";
    if (at + 12 + n > png.size()) break;
    Chunk c;
    c.type.assign(png.begin() + static_cast<long>(at + 4), png.begin() + static_cast<long>(at + 8));
    c.data.assign(png.begin() + static_cast<long>(at + 8), png.begin() + static_cast<long>(at + 8 + n));
    EXPECT_EQ(be32(png, at + 8 + n), slow_crc(png.data() + at + 4, n + 4)) << "CRC of chunk " << c.type;
    chunks.push_back(std::move(c));
    at += 12 + n;
  }
  return chunks;
}

// The zlib stream's payload when it holds stored blocks only; the Adler-32 checked.
std::vector<uint8_t> inflate_stored(const std::vector<uint8_t>& z) {
  std::vector<uint8_t> out;
  EXPECT_GE(z.size(), 6u);
  if (z.size() < 6) return out;
  EXPECT_EQ(z[0] & 0x0F, 8) << "compression method deflate";
  EXPECT_EQ((z[0] * 256 + z[1]) % 31, 0) << "zlib header check bits";
  EXPECT_EQ(z[1] & 0x20, 0) << "no preset dictionary";
  size_t at = 2;
  bool final = false;
  while (!final) {
    EXPECT_LT(at + 5, z.size());
    if (at + 5 > z.size()) return out;
    final = z[at] & 1;
    EXPECT_EQ((z[at] >> 1) & 3, 0) << "BTYPE 00 (stored) at byte " << at;
    const size_t len = z[at + 1] | (z[at + 2] << 8), nlen = z[at + 3] | (z[at + 4] << 8);
    EXPECT_EQ(len ^ 0xFFFF, nlen);
    at += 5;
    EXPECT_LE(at + len, z.size());
    if (at + len > z.size()) return out;
    out.insert(out.end(), z.begin() + static_cast<long>(at), z.begin() + static_cast<long>(at + len));
    at += len;
  }
  EXPECT_EQ(at + 4, z.size()) << "the Adler-32 ends the stream";
  if (at + 4 <= z.size()) {
    EXPECT_EQ(be32(z, at), slow_adler(out));
  }
  return out;
}

std::vector<uint8_t> inflate_any(const std::vector<uint8_t>& z, size_t expected) {
#ifdef PIANOLA_TEST_ZLIB
  if (z.size() > 1 && ((z[2] >> 1) & 3) != 0) {
    std::vector<uint8_t> out(expected);
    uLongf n = static_cast<uLongf>(expected);
    EXPECT_EQ(uncompress(out.data(), &n, z.data(), static_cast<uLong>(z.size())), Z_OK);
    out.resize(n);
    return out;
  }
#endif
  (void)expected;
  return inflate_stored(z);
}

Decoded decode(const std::vector<uint8_t>& png) {
  Decoded d;
  const auto chunks = read_chunks(png);
  EXPECT_GE(chunks.size(), 3u);
  if (chunks.size() < 3) return d;
  EXPECT_EQ(chunks.front().type, "IHDR");
  EXPECT_EQ(chunks.back().type, "IEND");
  EXPECT_TRUE(chunks.back().data.empty());
  const auto& ihdr = chunks.front().data;
  EXPECT_EQ(ihdr.size(), 13u);
  if (ihdr.size() != 13) return d;
  d.width = static_cast<int>(be32(ihdr, 0));
  d.height = static_cast<int>(be32(ihdr, 4));
  EXPECT_EQ(ihdr[8], 8) << "bit depth";
  EXPECT_EQ(ihdr[9], 2) << "colour type RGB";
  EXPECT_EQ(ihdr[10], 0);
  EXPECT_EQ(ihdr[11], 0);
  EXPECT_EQ(ihdr[12], 0) << "no interlace";
  std::vector<uint8_t> z;
  for (size_t i = 1; i + 1 < chunks.size(); ++i) {
    EXPECT_EQ(chunks[i].type, "IDAT");
    z.insert(z.end(), chunks[i].data.begin(), chunks[i].data.end());
  }
  const size_t stride = 1 + 3 * static_cast<size_t>(d.width);
  const auto raw = inflate_any(z, stride * static_cast<size_t>(d.height));
  EXPECT_EQ(raw.size(), stride * static_cast<size_t>(d.height));
  if (raw.size() != stride * static_cast<size_t>(d.height)) return d;
  for (int y = 0; y < d.height; ++y) {
    EXPECT_EQ(raw[static_cast<size_t>(y) * stride], 0) << "filter type None on row " << y;
    d.rgb.insert(d.rgb.end(), raw.begin() + static_cast<long>(y * stride + 1),
                 raw.begin() + static_cast<long>((y + 1) * stride));
  }
  return d;
}

size_t count_color(const Decoded& d, Rgb color) {
  size_t n = 0;
  for (int y = 0; y < d.height; ++y)
    for (int x = 0; x < d.width; ++x) n += d.at(x, y) == color;
  return n;
}

// --- checksums, canvas, font ---

TEST(PlotChecksums, KnownValues) {
  const std::string check = "123456789";  // the CRC-32 check value of ISO 3309 / ITU-T V.42
  const std::span<const uint8_t> bytes(reinterpret_cast<const uint8_t*>(check.data()), check.size());
  EXPECT_EQ(crc32(0, bytes), 0xCBF43926u);
  EXPECT_EQ(crc32(crc32(0, bytes.first(4)), bytes.subspan(4)), 0xCBF43926u);
  const std::string wiki = "Wikipedia";  // Adler-32's example: 0x11E60398
  EXPECT_EQ(adler32(1, {reinterpret_cast<const uint8_t*>(wiki.data()), wiki.size()}), 0x11E60398u);
  std::vector<uint8_t> big(200000);
  for (size_t i = 0; i < big.size(); ++i) big[i] = static_cast<uint8_t>(255 - i % 7);
  EXPECT_EQ(adler32(1, big), slow_adler(big));  // long runs of large bytes: the modulo is taken in time
  EXPECT_EQ(crc32(0, big), slow_crc(big.data(), big.size()));
}

TEST(PlotCanvas, LinesRectanglesAndClipping) {
  Canvas c(64, 48, kWhite);
  c.draw_line(10, 20, 50, 20, kRed, 2);
  for (int x = 10; x <= 50; ++x) {
    EXPECT_EQ(c.at(x, 20), kRed) << x;
    EXPECT_EQ(c.at(x, 21), kRed) << x;  // thickness 2
    EXPECT_EQ(c.at(x, 22), kWhite) << x;
    EXPECT_EQ(c.at(x, 19), kWhite) << x;
  }
  EXPECT_EQ(c.at(9, 20), kWhite);
  EXPECT_EQ(c.at(52, 20), kWhite);
  c.draw_line(0, 0, 30, 30, kRed, 2);
  for (int k = 0; k <= 30; ++k) EXPECT_EQ(c.at(k, k), kRed) << k;
  // Far outside: clipped before stepping, the visible part drawn.
  c.draw_line(-1e12, 40, 1e12, 40, kRed, 1);
  EXPECT_EQ(c.at(0, 40), kRed);
  EXPECT_EQ(c.at(63, 40), kRed);
  c.set_clip({0, 0, 10, 10});
  c.fill_rect({-5, -5, 100, 100}, Rgb{0, 0, 255});
  c.reset_clip();
  EXPECT_EQ(c.at(9, 9), (Rgb{0, 0, 255}));
  EXPECT_EQ(c.at(11, 3), kWhite);  // right of the clip, off the diagonal
  EXPECT_EQ(c.at(3, 11), kWhite);  // below the clip
  EXPECT_EQ(c.at(63, 47), kWhite);
}

TEST(PlotFont, EveryGlyphHasInkAndIsItsOwn) {
  std::set<std::vector<uint8_t>> seen;
  for (int code = 33; code <= 126; ++code) {
    const uint8_t* rows = glyph_rows(static_cast<char>(code));
    std::vector<uint8_t> g(rows, rows + kGlyphHeight);
    int ink = 0;
    for (const uint8_t r : g) ink += r != 0;
    EXPECT_GT(ink, 0) << "'" << static_cast<char>(code) << "' has no ink";
    EXPECT_TRUE(seen.insert(g).second) << "'" << static_cast<char>(code) << "' looks like another glyph";
  }
  const uint8_t* space = glyph_rows(' ');
  for (int r = 0; r < kGlyphHeight; ++r) EXPECT_EQ(space[r], 0);
  EXPECT_EQ(glyph_rows('\x7f'), glyph_rows('?'));
}

TEST(PlotCanvas, TextChangesPixelsInsideItsBox) {
  Canvas c(100, 40, kWhite);
  c.draw_text(10, 5, "F1 0.5", kRed, 2);
  int inked = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 100; ++x)
      if (c.at(x, y) != kWhite) {
        ++inked;
        EXPECT_GE(x, 10);
        EXPECT_LT(x, 10 + text_width("F1 0.5", 2));
        EXPECT_GE(y, 5);
        EXPECT_LT(y, 5 + text_height(2));
      }
  EXPECT_GT(inked, 40);
  EXPECT_EQ(text_width("F1 0.5", 2), (6 * 6 - 1) * 2);
  // 'F' at scale 2: its top row is five font pixels of ink, ten canvas pixels.
  for (int x = 10; x < 20; ++x) EXPECT_EQ(c.at(x, 5), kRed);
  Canvas up(40, 100, kWhite);
  up.draw_text_up(5, 90, "ab", kRed, 1);
  bool any = false;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 40; ++x)
      if (up.at(x, y) != kWhite) {
        any = true;
        EXPECT_GE(x, 5);
        EXPECT_LT(x, 5 + kGlyphHeight);
        EXPECT_LT(y, 90);
        EXPECT_GE(y, 90 - text_width("ab", 1));
      }
  EXPECT_TRUE(any);
}

// --- PNG ---

TEST(PlotPng, StoredBlocksDecodeToTheCanvas) {
  // 300 x 100 RGB is 90,100 bytes of rows: two stored blocks.
  Canvas c(300, 100, Rgb{10, 20, 30});
  c.draw_line(5, 50, 295, 50, kRed, 2);
  c.draw_text(20, 10, "Hello", kWhite, 2);
  const auto png = encode_png(c, Deflate::kStored);
  const Decoded d = decode(png);
  ASSERT_EQ(d.width, 300);
  ASSERT_EQ(d.height, 100);
  EXPECT_EQ(d.rgb, c.pixels());
  EXPECT_EQ(d.at(0, 0), (Rgb{10, 20, 30}));
  EXPECT_EQ(d.at(299, 99), (Rgb{10, 20, 30}));
  for (int x = 5; x <= 295; ++x) EXPECT_EQ(d.at(x, 50), kRed) << x;
  EXPECT_GT(count_color(d, kWhite), 50u);
}

TEST(PlotPng, CompressedIsValidAndSmaller) {
  Canvas c(200, 120, kWhite);
  c.draw_line(0, 0, 199, 119, kRed, 2);
  const auto stored = encode_png(c, Deflate::kStored);
  const auto png = encode_png(c);
  const auto chunks = read_chunks(png);  // CRCs checked
  ASSERT_GE(chunks.size(), 3u);
  EXPECT_EQ(be32(chunks[0].data, 0), 200u);
  EXPECT_EQ(be32(chunks[0].data, 4), 120u);
  if (!plot_zlib_available()) {
    EXPECT_EQ(png, stored);
    return;
  }
  EXPECT_LT(png.size(), stored.size() / 10);
#ifdef PIANOLA_TEST_ZLIB
  EXPECT_EQ(decode(png).rgb, c.pixels());
#endif
}

// --- CSV ---

TEST(PlotCsv, ReadsNamedColumns) {
  const std::string text =
      "run,condition,seed,env_steps,eval_f1\r\n"
      "ot-s1,ot,1,12000,0.12\r\n"
      "\"base, s1\",base,1,1.2e4,-0\r\n"
      "\n";
  auto csv = parse_csv_columns(text, "runs.csv", {"run", "condition"}, {"env_steps", "eval_f1"});
  ASSERT_TRUE(csv.ok()) << csv.status().message();
  EXPECT_EQ(csv->text[0], (std::vector<std::string>{"ot-s1", "base, s1"}));
  EXPECT_EQ(csv->text[1], (std::vector<std::string>{"ot", "base"}));
  EXPECT_EQ(csv->numbers[0], (std::vector<double>{12000, 12000}));
  EXPECT_EQ(csv->numbers[1], (std::vector<double>{0.12, 0}));
  EXPECT_EQ(csv->lines, (std::vector<int>{2, 3}));
}

TEST(PlotCsv, ErrorsNameFileLineAndColumn) {
  const std::string header = "run,condition,env_steps,eval_f1\n";
  auto message = [&](const std::string& body, std::vector<std::string> numbers = {"env_steps", "eval_f1"}) {
    auto csv = parse_csv_columns(header + body, "runs.csv", {"run"}, numbers);
    EXPECT_FALSE(csv.ok());
    return csv.ok() ? std::string() : csv.status().message();
  };
  EXPECT_EQ(message("a,ot,1,0.1\na,ot,2,abc\n"), "runs.csv:3: column 'eval_f1': 'abc' is not a number");
  EXPECT_EQ(message("a,ot,1 ,0.1\n"), "runs.csv:2: column 'env_steps': '1 ' is not a number");
  EXPECT_EQ(message("a,ot,0x10,0.1\n"), "runs.csv:2: column 'env_steps': '0x10' is not a number");
  EXPECT_EQ(message("a,ot,1,nan\n"), "runs.csv:2: column 'eval_f1': 'nan' is not a finite number");
  EXPECT_EQ(message("a,ot,1,1e999\n"), "runs.csv:2: column 'eval_f1': '1e999' is out of range for a double");
  EXPECT_NE(message("a,ot,1,\n").find("runs.csv:2: column 'eval_f1': '' is not a number (the cell is empty"),
            std::string::npos);
  EXPECT_NE(message("a,ot,1\n").find("runs.csv:2: 3 fields, but the header has 4"), std::string::npos);
  EXPECT_NE(message("\"a,ot,1,2\n").find("runs.csv:2: the quote opened at column 1 is not closed"), std::string::npos);
  EXPECT_NE(message("a,ot,1,2\n", {"wall_s"}).find("runs.csv:1: no column 'wall_s' in the header (it has: run, "),
            std::string::npos);
  auto empty = parse_csv_columns("", "runs.csv", {"run"}, {});
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("runs.csv: the file is empty"), std::string::npos);
  auto missing = read_csv_columns("/nonexistent/runs.csv", {"run"}, {});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/runs.csv"), std::string::npos);
}

// --- ticks and charts ---

TEST(PlotTicks, OneTwoFiveStepsAndSuffixes) {
  const Ticks x = nice_ticks(12000, 144000, 8, false);
  EXPECT_EQ(x.step, 20000);
  EXPECT_EQ(x.lo, 0);
  EXPECT_EQ(x.hi, 160000);
  EXPECT_EQ(x.labels, (std::vector<std::string>{"0", "20k", "40k", "60k", "80k", "100k", "120k", "140k", "160k"}));
  const Ticks y = nice_ticks(0, 1, 5, true);
  EXPECT_EQ(y.labels, (std::vector<std::string>{"0.0", "0.2", "0.4", "0.6", "0.8", "1.0"}));
  const Ticks m = nice_ticks(0, 2.4e6, 5, false);
  EXPECT_EQ(m.step, 500000);
  EXPECT_EQ(m.labels.back(), "2.5M");
  const Ticks fine = nice_ticks(-0.013, 0.042, 6, false);
  EXPECT_EQ(fine.step, 0.01);
  EXPECT_EQ(fine.labels.front(), "-0.02");
  EXPECT_EQ(fine.labels[2], "0.00");
  const Ticks flat = nice_ticks(5, 5, 5, false);  // one value: widened
  EXPECT_LT(flat.lo, 5);
  EXPECT_GT(flat.hi, 5);
}

TEST(PlotChart, TwoGroupsGetTwoPaletteColours) {
  std::vector<Series> series = {
      {"ot-s1", "ot", {{12000, 0.1}, {24000, 0.3}, {36000, 0.5}}},
      {"ot-s2", "ot", {{12000, 0.15}, {36000, 0.55}, {24000, 0.35}}},
      {"base-s1", "base", {{12000, 0.05}, {24000, 0.1}, {36000, 0.2}}},
  };
  ChartOptions o;
  o.title = "F1 vs env steps";
  o.xlabel = "env steps";
  o.ylabel = "eval F1";
  o.ymin = 0;
  o.ymax = 1;
  auto chart = draw_line_chart(series, o);
  ASSERT_TRUE(chart.ok()) << chart.status().message();
  const Decoded d = decode(encode_png(*chart, Deflate::kStored));
  ASSERT_EQ(d.width, 900);
  ASSERT_EQ(d.height, 560);
  EXPECT_EQ(d.at(0, 0), kBackground);
  EXPECT_EQ(d.at(899, 559), kBackground);
  EXPECT_GT(count_color(d, palette_color(0)), 200u);  // ot: two lines
  EXPECT_GT(count_color(d, palette_color(1)), 100u);  // base
  EXPECT_EQ(count_color(d, palette_color(2)), 0u);    // no third group
  EXPECT_NE(palette_color(0), palette_color(1));
}

TEST(PlotChart, RefusesWhatItCannotDraw) {
  ChartOptions o;
  EXPECT_FALSE(draw_line_chart({}, o).ok());
  EXPECT_FALSE(draw_line_chart({{"a", "a", {}}}, o).ok());
  std::vector<Series> one = {{"a", "a", {{0, 0}}}};
  EXPECT_TRUE(draw_line_chart(one, o).ok());  // a single point is drawn as a marker
  o.ymin = 1;
  o.ymax = 0;
  auto bad = draw_line_chart(one, o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("ymin must be below ymax"), std::string::npos);
  o.ymin = o.ymax = std::nullopt;
  o.width = 10;
  EXPECT_FALSE(draw_line_chart(one, o).ok());
}

// --- the command ---

struct CliRun {
  int rc = -1;
  std::string out, err;
};

CliRun pianola_plot(const std::vector<std::string>& args, const std::string& dir) {
  std::vector<std::string> argv = {PIANOLA_BINARY, "plot"};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string log = dir + "/stderr.txt";
  std::filesystem::remove(log);
  auto child = ChildProcess::spawn(argv, {{}, true, log});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  if (!child.ok()) return r;
  r.out = child->read_stdout();
  r.rc = child->wait(std::chrono::seconds(60)).value_or(-1);
  r.err = testing::read_text(log);
  return r;
}

TEST(PlotCommand, WritesAPngAndNamesABadCell) {
  const std::string dir = testing::temp_dir("plot");
  const std::string csv = dir + "/runs.csv", png = dir + "/f1.png";
  std::ofstream(csv) << "run,condition,seed,env_steps,updates,wall_s,cpu_s,eval_f1\n"
                        "ot-s1,ot,1,12000,3000,61.2,110.5,0.12\n"
                        "ot-s1,ot,1,24000,6000,122.0,220.1,0.31\n"
                        "base-s1,base,1,12000,3000,60.0,108.0,0.05\n"
                        "base-s1,base,1,24000,6000,121.0,219.0,0.11\n";
  CliRun ok = pianola_plot({"--csv", csv, "--x", "env_steps", "--y", "eval_f1", "--group", "condition", "--ymin", "0",
                            "--ymax", "1", "--out", png},
                           dir);
  ASSERT_EQ(ok.rc, 0) << ok.err;
  EXPECT_NE(ok.out.find("2 series"), std::string::npos) << ok.out;
  const std::string bytes = testing::read_text(png);
  const Decoded d = decode(std::vector<uint8_t>(bytes.begin(), bytes.end()));
  EXPECT_EQ(d.width, 900);
  EXPECT_EQ(d.height, 560);
  EXPECT_GT(count_color(d, palette_color(0)), 50u);
  EXPECT_GT(count_color(d, palette_color(1)), 50u);

  std::ofstream(csv, std::ios::app) << "base-s1,base,1,36000,9000,180.0,330.0,abc\n";
  CliRun bad = pianola_plot({"--csv", csv, "--x", "wall_s", "--y", "eval_f1", "--out", dir + "/bad.png"}, dir);
  EXPECT_EQ(bad.rc, 1);
  EXPECT_NE(bad.err.find(csv + ":6: column 'eval_f1': 'abc' is not a number"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.png"));

  CliRun usage = pianola_plot({"--csv", csv, "--y", "eval_f1", "--out", png}, dir);
  EXPECT_EQ(usage.rc, 2);
  EXPECT_NE(usage.err.find("give --x"), std::string::npos) << usage.err;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pianola::plot
