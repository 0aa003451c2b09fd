// pianola's built-in bitmap font: 5x8 glyphs (7 rows above the baseline, 1 row of descender) for
// printable ASCII 32..126, drawn by hand for the plots. No font files, nothing to install.
#pragma once

#include <cstdint>

namespace pianola::plot {

inline constexpr int kGlyphWidth = 5;    // pixels of ink per glyph, at scale 1
inline constexpr int kGlyphHeight = 8;   // rows 0..6 above and on the baseline, row 7 the descender
inline constexpr int kGlyphAdvance = 6;  // glyph width plus one column of space
inline constexpr int kLineHeight = 10;   // glyph height plus two rows of space

// The glyph of `c` as 8 row masks (bit 4 = leftmost column). Characters outside 32..126 draw as '?'.
// Thread-safe (the table is constant).
const uint8_t* glyph_rows(char c);

}  // namespace pianola::plot
