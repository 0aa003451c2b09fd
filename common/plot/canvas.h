// A tiny RGB raster for pianola's plots: filled rectangles, thick lines, bitmap text.
//
// Coordinates are pixels, x to the right and y down from the top-left corner. Everything drawn is
// clipped to the canvas and to the current clip rectangle, so callers may draw partly (or wholly)
// outside. Not thread-safe; one canvas per thread.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

namespace pianola::plot {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

struct Rect {
  int x = 0, y = 0, width = 0, height = 0;  // the pixels x..x+width-1, y..y+height-1
};

class Canvas {
 public:
  // A width x height canvas (each at least 1; checked) filled with `background`.
  Canvas(int width, int height, Rgb background);

  int width() const { return width_; }
  int height() const { return height_; }
  Rgb at(int x, int y) const;  // precondition: inside the canvas (checked)
  // Row-major RGB bytes, 3 per pixel, width * 3 per row.
  const std::vector<uint8_t>& pixels() const { return pixels_; }

  // Restricts drawing to `clip` (intersected with the canvas); reset_clip() lifts it.
  void set_clip(Rect clip);
  void reset_clip();

  void set(int x, int y, Rgb color);  // ignored outside the clip
  void fill_rect(Rect rect, Rgb color);
  // A line from (x0, y0) to (x1, y1), both ends included (Bresenham), `thickness` pixels wide
  // (a square brush; 1 or more). Coordinates far outside the canvas are clipped before stepping.
  void draw_line(double x0, double y0, double x1, double y1, Rgb color, int thickness);

  // `text` in the built-in font (common/plot/font.h) with its top-left corner at (x, y), each font
  // pixel drawn as a scale x scale square. draw_text_up turns it 90 degrees counter-clockwise (reads
  // bottom to top) with its bottom-left corner at (x, y).
  void draw_text(int x, int y, std::string_view text, Rgb color, int scale);
  void draw_text_up(int x, int y, std::string_view text, Rgb color, int scale);

 private:
  int width_, height_;
  Rect clip_;
  std::vector<uint8_t> pixels_;
};

// Size in pixels of `text` drawn at `scale` (one line; no trailing space column).
int text_width(std::string_view text, int scale);
int text_height(int scale);

}  // namespace pianola::plot
