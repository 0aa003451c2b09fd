#include "common/plot/png.h"

#include <algorithm>
#include <array>
#include <string_view>

#include "common/status.h"

#ifdef PIANOLA_PLOT_ZLIB
#include <zlib.h>
#endif

namespace pianola::plot {
namespace {

constexpr std::array<uint32_t, 256> make_crc_table() {
  std::array<uint32_t, 256> table{};
  for (uint32_t n = 0; n < 256; ++n) {
    uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[n] = c;
  }
  return table;
}

constexpr std::array<uint32_t, 256> kCrcTable = make_crc_table();

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  out.push_back(static_cast<uint8_t>(v >> 24));
  out.push_back(static_cast<uint8_t>(v >> 16));
  out.push_back(static_cast<uint8_t>(v >> 8));
  out.push_back(static_cast<uint8_t>(v));
}

// length, type, data, CRC of type + data
void put_chunk(std::vector<uint8_t>& out, std::string_view type, std::span<const uint8_t> data) {
  PIANOLA_CHECK(type.size() == 4 && data.size() <= 0x7FFFFFFFu);
  put_u32(out, static_cast<uint32_t>(data.size()));
  const size_t type_at = out.size();
  for (const char c : type) out.push_back(static_cast<uint8_t>(c));
  out.insert(out.end(), data.begin(), data.end());
  put_u32(out, crc32(0, std::span<const uint8_t>(out).subspan(type_at)));
}

// A zlib stream (RFC 1950) of stored deflate blocks (RFC 1951, BTYPE 00), 65535 bytes at most each.
std::vector<uint8_t> zlib_stored(std::span<const uint8_t> raw) {
  constexpr size_t kMaxBlock = 65535;
  std::vector<uint8_t> out;
  out.reserve(raw.size() + raw.size() / kMaxBlock * 5 + 16);
  out.push_back(0x78);  // CM 8 (deflate), CINFO 7 (32 KiB window)
  out.push_back(0x01);  // FLEVEL 0, no dictionary; 0x7801 is a multiple of 31
  size_t at = 0;
  do {
    const size_t n = std::min(kMaxBlock, raw.size() - at);
    const bool last = at + n == raw.size();
    out.push_back(last ? 1 : 0);  // BFINAL, BTYPE 00; the rest of the byte is padding
    out.push_back(static_cast<uint8_t>(n));
    out.push_back(static_cast<uint8_t>(n >> 8));
    out.push_back(static_cast<uint8_t>(~n));
    out.push_back(static_cast<uint8_t>(~n >> 8));
    out.insert(out.end(), raw.begin() + static_cast<std::ptrdiff_t>(at),
               raw.begin() + static_cast<std::ptrdiff_t>(at + n));
    at += n;
  } while (at < raw.size());
  put_u32(out, adler32(1, raw));
  return out;
}

#ifdef PIANOLA_PLOT_ZLIB
std::vector<uint8_t> zlib_compressed(std::span<const uint8_t> raw) {
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<uint8_t> out(size);
  const int rc = compress2(out.data(), &size, raw.data(), static_cast<uLong>(raw.size()), Z_BEST_COMPRESSION);
  PIANOLA_CHECK(rc == Z_OK, "compress2 with a buffer of compressBound bytes cannot fail");
  out.resize(size);
  return out;
}
#endif

}  // namespace

uint32_t crc32(uint32_t crc, std::span<const uint8_t> bytes) {
  crc = ~crc;
  for (const uint8_t b : bytes) crc = kCrcTable[(crc ^ b) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

uint32_t adler32(uint32_t adler, std::span<const uint8_t> bytes) {
  constexpr uint32_t kMod = 65521;
  constexpr size_t kRun = 5552;  // the longest run whose sums cannot overflow 32 bits
  uint32_t a = adler & 0xFFFF, b = adler >> 16;
  size_t at = 0;
  while (at < bytes.size()) {
    const size_t end = std::min(bytes.size(), at + kRun);
    for (; at < end; ++at) {
      a += bytes[at];
      b += a;
    }
    a %= kMod;
    b %= kMod;
  }
  return (b << 16) | a;
}

bool plot_zlib_available() {
#ifdef PIANOLA_PLOT_ZLIB
  return true;
#else
  return false;
#endif
}

std::vector<uint8_t> encode_png(const Canvas& canvas, Deflate deflate) {
  const size_t w = static_cast<size_t>(canvas.width()), h = static_cast<size_t>(canvas.height());
  std::vector<uint8_t> raw;  // each row: filter byte 0, then RGB
  raw.reserve(h * (1 + 3 * w));
  const auto& px = canvas.pixels();
  for (size_t y = 0; y < h; ++y) {
    raw.push_back(0);
    raw.insert(raw.end(), px.begin() + static_cast<std::ptrdiff_t>(y * 3 * w),
               px.begin() + static_cast<std::ptrdiff_t>((y + 1) * 3 * w));
  }

  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<uint8_t> ihdr;
  put_u32(ihdr, static_cast<uint32_t>(w));
  put_u32(ihdr, static_cast<uint32_t>(h));
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // bit depth 8, colour type 2 (RGB), deflate, filter 0, no interlace
  put_chunk(out, "IHDR", ihdr);
#ifdef PIANOLA_PLOT_ZLIB
  const std::vector<uint8_t> idat = deflate == Deflate::kCompressed ? zlib_compressed(raw) : zlib_stored(raw);
#else
  (void)deflate;
  const std::vector<uint8_t> idat = zlib_stored(raw);
#endif
  put_chunk(out, "IDAT", idat);
  put_chunk(out, "IEND", {});
  return out;
}

}  // namespace pianola::plot
