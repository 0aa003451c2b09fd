// PNG files of a Canvas: 8-bit RGB, no interlace, filter type 0 (None) on every row.
//
// The IDAT data is a zlib stream. Deflate::kStored writes stored (uncompressed) deflate blocks and
// needs no library: any PNG reader accepts it, and a test can read the pixels back by hand. With
// zlib present at build time (plot_zlib_available()), Deflate::kCompressed compresses with it (a
// 900x560 plot shrinks from 1.5 MB to tens of kB); without zlib it falls back to stored blocks.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/plot/canvas.h"

namespace pianola::plot {

// CRC-32 (ISO 3309, as PNG chunks use) and Adler-32 (as zlib streams end with), continuing from
// `crc` / `adler`: crc32(crc32(0, a), b) == crc32(0, a + b); adler32 starts from 1.
uint32_t crc32(uint32_t crc, std::span<const uint8_t> bytes);
uint32_t adler32(uint32_t adler, std::span<const uint8_t> bytes);

enum class Deflate { kStored, kCompressed };

bool plot_zlib_available();

// The bytes of a PNG file showing `canvas`.
std::vector<uint8_t> encode_png(const Canvas& canvas, Deflate deflate = Deflate::kCompressed);

}  // namespace pianola::plot
