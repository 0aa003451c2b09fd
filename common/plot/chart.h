// Line charts for learning curves: one line per series, coloured by group from a fixed
// colour-blind-safe palette, with axes, 1-2-5 ticks, grid, legend (one entry per group), title and
// axis labels, drawn on a Canvas in the built-in font.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/plot/canvas.h"
#include "common/status.h"

namespace pianola::plot {

struct Point {
  double x = 0, y = 0;
};

struct Series {
  std::string label;          // e.g. the run
  std::string group;          // series of one group share a colour and a legend entry (e.g. the condition)
  std::vector<Point> points;  // any order; drawn sorted by x (stable)
};

struct ChartOptions {
  std::string title, xlabel, ylabel;
  int width = 900, height = 560;  // pixels; at least 240 x 160
  // A fixed y range (both or neither); without it the range is the data's, widened to whole ticks.
  std::optional<double> ymin, ymax;
};

// The palette (Okabe and Ito's colour-blind-safe colours, yellow left out: too pale on white);
// group i gets palette_color(i), cycling after palette_size() groups.
Rgb palette_color(size_t group_index);
size_t palette_size();
inline constexpr Rgb kBackground{255, 255, 255};

// Ticks of an axis: multiples of step (1, 2 or 5 times a power of ten) in [lo, hi].
struct Ticks {
  double lo = 0, hi = 1, step = 0.2;  // the axis range
  std::vector<double> values;
  std::vector<std::string> labels;  // "0.25", "20k", "1.5M": one format for the whole axis
};

// About `target` ticks for data in [lo, hi]. With `fixed`, the range is exactly [lo, hi]; otherwise
// it is widened to the ticks just outside the data (an empty range is widened first).
// Precondition: lo <= hi, both finite.
Ticks nice_ticks(double lo, double hi, int target, bool fixed);

// The chart. Errors (invalid_argument): no points at all, a non-finite coordinate, ymin >= ymax or
// only one of them, a size out of 240..8000 x 160..8000.
Result<Canvas> draw_line_chart(const std::vector<Series>& series, const ChartOptions& options);

}  // namespace pianola::plot
