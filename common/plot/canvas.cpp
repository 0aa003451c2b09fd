#include "common/plot/canvas.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "common/plot/font.h"
#include "common/status.h"

namespace pianola::plot {
namespace {

Rect intersect(Rect a, Rect b) {
  const int x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const int x1 = std::min(a.x + a.width, b.x + b.width), y1 = std::min(a.y + a.height, b.y + b.height);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

// Liang-Barsky: shortens the segment to the part inside [xmin, xmax] x [ymin, ymax]; false when
// none of it is inside.
bool clip_segment(double& x0, double& y0, double& x1, double& y1, double xmin, double ymin, double xmax, double ymax) {
  double t0 = 0, t1 = 1;
  const double dx = x1 - x0, dy = y1 - y0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0 - xmin, xmax - x0, y0 - ymin, ymax - y0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  const double ax = x0 + t0 * dx, ay = y0 + t0 * dy;
  x1 = x0 + t1 * dx;
  y1 = y0 + t1 * dy;
  x0 = ax;
  y0 = ay;
  return true;
}

}  // namespace

Canvas::Canvas(int width, int height, Rgb background) : width_(width), height_(height) {
  PIANOLA_CHECK(width >= 1 && height >= 1, "a canvas needs at least one pixel");
  pixels_.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  reset_clip();
  fill_rect({0, 0, width, height}, background);
}

Rgb Canvas::at(int x, int y) const {
  PIANOLA_CHECK(x >= 0 && x < width_ && y >= 0 && y < height_);
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)) * 3;
  return {pixels_[i], pixels_[i + 1], pixels_[i + 2]};
}

void Canvas::set_clip(Rect clip) { clip_ = intersect(clip, {0, 0, width_, height_}); }
void Canvas::reset_clip() { clip_ = {0, 0, width_, height_}; }

void Canvas::set(int x, int y, Rgb color) {
  if (x < clip_.x || y < clip_.y || x >= clip_.x + clip_.width || y >= clip_.y + clip_.height) return;
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)) * 3;
  pixels_[i] = color.r;
  pixels_[i + 1] = color.g;
  pixels_[i + 2] = color.b;
}

void Canvas::fill_rect(Rect rect, Rgb color) {
  const Rect r = intersect(rect, clip_);
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) set(x, y, color);
}

void Canvas::draw_line(double x0, double y0, double x1, double y1, Rgb color, int thickness) {
  PIANOLA_CHECK(thickness >= 1);
  if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) return;
  // Clip to the canvas plus the brush, so that no step is spent far outside.
  const double pad = thickness + 1;
  if (!clip_segment(x0, y0, x1, y1, -pad, -pad, width_ + pad, height_ + pad)) return;
  int x = static_cast<int>(std::lround(x0)), y = static_cast<int>(std::lround(y0));
  const int xe = static_cast<int>(std::lround(x1)), ye = static_cast<int>(std::lround(y1));
  const int dx = std::abs(xe - x), dy = -std::abs(ye - y);
  const int sx = x < xe ? 1 : -1, sy = y < ye ? 1 : -1;
  const int offset = (thickness - 1) / 2;  // the brush covers offset pixels before the centre
  int err = dx + dy;
  while (true) {
    fill_rect({x - offset, y - offset, thickness, thickness}, color);
    if (x == xe && y == ye) break;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y += sy;
    }
  }
}

void Canvas::draw_text(int x, int y, std::string_view text, Rgb color, int scale) {
  PIANOLA_CHECK(scale >= 1);
  for (const char c : text) {
    const uint8_t* rows = glyph_rows(c);
    for (int row = 0; row < kGlyphHeight; ++row)
      for (int col = 0; col < kGlyphWidth; ++col)
        if (rows[row] & (1u << (kGlyphWidth - 1 - col)))
          fill_rect({x + col * scale, y + row * scale, scale, scale}, color);
    x += kGlyphAdvance * scale;
  }
}

void Canvas::draw_text_up(int x, int y, std::string_view text, Rgb color, int scale) {
  PIANOLA_CHECK(scale >= 1);
  // Turned counter-clockwise: a glyph's row r becomes column r from the left, its column c the row c
  // from the bottom.
  for (const char c : text) {
    const uint8_t* rows = glyph_rows(c);
    for (int row = 0; row < kGlyphHeight; ++row)
      for (int col = 0; col < kGlyphWidth; ++col)
        if (rows[row] & (1u << (kGlyphWidth - 1 - col)))
          fill_rect({x + row * scale, y - (col + 1) * scale, scale, scale}, color);
    y -= kGlyphAdvance * scale;
  }
}

int text_width(std::string_view text, int scale) {
  if (text.empty()) return 0;
  return (static_cast<int>(text.size()) * kGlyphAdvance - (kGlyphAdvance - kGlyphWidth)) * scale;
}

int text_height(int scale) { return kGlyphHeight * scale; }

}  // namespace pianola::plot
