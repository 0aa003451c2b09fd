#include "common/plot/chart.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace pianola::plot {
namespace {

constexpr std::array<Rgb, 7> kPalette = {{
    {0x00, 0x72, 0xB2},  // blue
    {0xE6, 0x9F, 0x00},  // orange
    {0x00, 0x9E, 0x73},  // bluish green
    {0xD5, 0x5E, 0x00},  // vermillion
    {0xCC, 0x79, 0xA7},  // reddish purple
    {0x56, 0xB4, 0xE9},  // sky blue
    {0x00, 0x00, 0x00},  // black
}};
constexpr Rgb kInk{0x20, 0x20, 0x20};    // text, ticks
constexpr Rgb kFrame{0x50, 0x50, 0x50};  // the plot area's border
constexpr Rgb kGrid{0xE4, 0xE4, 0xE4};
constexpr size_t kMarkersUpTo = 60;  // series with at most this many points also get a marker per point

double nice_step(double raw) {
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / magnitude;
  if (norm <= 1 + 1e-9) return magnitude;
  if (norm <= 2 + 1e-9) return 2 * magnitude;
  if (norm <= 5 + 1e-9) return 5 * magnitude;
  return 10 * magnitude;
}

// One format for the whole axis: a k or M suffix for large values, as many decimals as the step needs.
void label_ticks(Ticks& t) {
  const double top = std::max(std::fabs(t.lo), std::fabs(t.hi));
  double divisor = 1;
  const char* suffix = "";
  if (top >= 1e6) {
    divisor = 1e6;
    suffix = "M";
  } else if (top >= 1e4) {
    divisor = 1e3;
    suffix = "k";
  }
  const double step = t.step / divisor;
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  for (const double v : t.values) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f%s", decimals, v / divisor, v == 0 ? "" : suffix);
    t.labels.emplace_back(buf);
  }
}

struct Layout {
  int scale;     // font scale of labels; the title is one more
  Rect plot;     // the plot area
  int legend_x;  // left edge of the legend box
  int tick_len;  // outside the frame
  int pad;       // space between the parts
};

int px_x(const Rect& plot, const Ticks& t, double x) {
  return plot.x + static_cast<int>(std::lround((x - t.lo) / (t.hi - t.lo) * (plot.width - 1)));
}
double fx(const Rect& plot, const Ticks& t, double x) { return plot.x + (x - t.lo) / (t.hi - t.lo) * (plot.width - 1); }
double fy(const Rect& plot, const Ticks& t, double y) {
  return plot.y + plot.height - 1 - (y - t.lo) / (t.hi - t.lo) * (plot.height - 1);
}

// Groups in order of first appearance.
std::vector<std::string> groups_of(const std::vector<Series>& series) {
  std::vector<std::string> groups;
  for (const auto& s : series)
    if (std::find(groups.begin(), groups.end(), s.group) == groups.end()) groups.push_back(s.group);
  return groups;
}

std::string shortened(const std::string& text, size_t max_chars) {
  if (text.size() <= max_chars) return text;
  return text.substr(0, max_chars - 2) + "..";
}

Status check_inputs(const std::vector<Series>& series, const ChartOptions& o) {
  if (o.width < 240 || o.width > 8000 || o.height < 160 || o.height > 8000)
    return invalid_argument("plot size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                            " is out of range; give a width of 240..8000 and a height of 160..8000 pixels");
  if (o.ymin.has_value() != o.ymax.has_value()) return invalid_argument("give both ymin and ymax, or neither");
  if (o.ymin && !(std::isfinite(*o.ymin) && std::isfinite(*o.ymax) && *o.ymin < *o.ymax))
    return invalid_argument("ymin must be below ymax (both finite numbers)");
  size_t points = 0;
  for (const auto& s : series)
    for (const auto& p : s.points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y))
        return invalid_argument("series '" + s.label + "' has a point that is not finite");
      ++points;
    }
  if (points == 0) return invalid_argument("nothing to plot: no series has a point");
  return Status::success();
}

void draw_legend(Canvas& c, const std::vector<std::string>& groups, const Layout& l, size_t max_chars) {
  const int s = l.scale, line = text_height(s) + 4 * s, swatch = 8 * s, pad = 4 * s;
  const int max_rows = std::max(1, (l.plot.height - 2 * pad) / line);
  const size_t shown =
      groups.size() <= static_cast<size_t>(max_rows) ? groups.size() : static_cast<size_t>(max_rows - 1);
  int label_w = 0;
  for (size_t i = 0; i < shown; ++i) label_w = std::max(label_w, text_width(shortened(groups[i], max_chars), s));
  const std::string more = "+" + std::to_string(groups.size() - shown) + " more";
  if (shown < groups.size()) label_w = std::max(label_w, text_width(more, s));
  const int rows = static_cast<int>(shown) + (shown < groups.size() ? 1 : 0);
  const Rect box{l.legend_x, l.plot.y, 2 * pad + swatch + pad + label_w, 2 * pad + rows * line - 4 * s};
  c.fill_rect(box, kFrame);
  c.fill_rect({box.x + 1, box.y + 1, box.width - 2, box.height - 2}, kBackground);
  for (size_t i = 0; i < shown; ++i) {
    const int y = box.y + pad + static_cast<int>(i) * line;
    const int mid = y + text_height(s) / 2;
    c.fill_rect({box.x + pad, mid - s, swatch, 2 * s}, palette_color(i));
    c.draw_text(box.x + 2 * pad + swatch, y, shortened(groups[i], max_chars), kInk, s);
  }
  if (shown < groups.size())
    c.draw_text(box.x + 2 * pad + swatch, box.y + pad + static_cast<int>(shown) * line, more, kInk, s);
}

void draw_series(Canvas& c, const Series& s, Rgb color, const Rect& plot, const Ticks& xt, const Ticks& yt, int scale) {
  std::vector<Point> pts = s.points;
  std::stable_sort(pts.begin(), pts.end(), [](const Point& a, const Point& b) { return a.x < b.x; });
  for (size_t i = 1; i < pts.size(); ++i)
    c.draw_line(fx(plot, xt, pts[i - 1].x), fy(plot, yt, pts[i - 1].y), fx(plot, xt, pts[i].x), fy(plot, yt, pts[i].y),
                color, 2);
  if (pts.size() > kMarkersUpTo) return;
  const int m = 2 + scale;  // marker side
  for (const auto& p : pts) {
    const double x = fx(plot, xt, p.x), y = fy(plot, yt, p.y);
    if (std::fabs(x) > 1e6 || std::fabs(y) > 1e6) continue;
    c.fill_rect({static_cast<int>(std::lround(x)) - m / 2, static_cast<int>(std::lround(y)) - m / 2, m, m}, color);
  }
}

// Grid, ticks with their labels, and the frame of the plot area.
void draw_axes(Canvas& c, const Layout& l, const Ticks& xt, const Ticks& yt) {
  const Rect& p = l.plot;
  const int s = l.scale;
  for (size_t i = 0; i < xt.values.size(); ++i) {
    const int x = px_x(p, xt, xt.values[i]);
    c.fill_rect({x, p.y, 1, p.height}, kGrid);
    c.fill_rect({x, p.y + p.height, 1, l.tick_len}, kInk);
    const int w = text_width(xt.labels[i], s);
    c.draw_text(x - w / 2, p.y + p.height + l.tick_len + s * 2, xt.labels[i], kInk, s);
  }
  for (size_t i = 0; i < yt.values.size(); ++i) {
    const int y = static_cast<int>(std::lround(fy(p, yt, yt.values[i])));
    c.fill_rect({p.x, y, p.width, 1}, kGrid);
    c.fill_rect({p.x - l.tick_len, y, l.tick_len, 1}, kInk);
    const int w = text_width(yt.labels[i], s);
    c.draw_text(p.x - l.tick_len - s * 2 - w, y - text_height(s) / 2 + s / 2, yt.labels[i], kInk, s);
  }
  c.fill_rect({p.x - 1, p.y - 1, p.width + 2, 1}, kFrame);
  c.fill_rect({p.x - 1, p.y + p.height, p.width + 2, 1}, kFrame);
  c.fill_rect({p.x - 1, p.y - 1, 1, p.height + 2}, kFrame);
  c.fill_rect({p.x + p.width, p.y - 1, 1, p.height + 2}, kFrame);
}

// The title (one size larger when it fits) and the axis labels (the y label reads bottom to top).
void draw_labels(Canvas& c, const Layout& l, const ChartOptions& o) {
  const Rect& p = l.plot;
  const int s = l.scale;
  if (!o.title.empty()) {
    const int ts = text_width(o.title, s + 1) <= o.width - 2 * l.pad ? s + 1 : s;
    c.draw_text((o.width - text_width(o.title, ts)) / 2, l.pad, o.title, kInk, ts);
  }
  if (!o.xlabel.empty())
    c.draw_text(p.x + (p.width - text_width(o.xlabel, s)) / 2,
                p.y + p.height + l.tick_len + 2 * s + text_height(s) + l.pad, o.xlabel, kInk, s);
  if (!o.ylabel.empty()) c.draw_text_up(l.pad, p.y + (p.height + text_width(o.ylabel, s)) / 2, o.ylabel, kInk, s);
}

}  // namespace

Rgb palette_color(size_t group_index) { return kPalette[group_index % kPalette.size()]; }
size_t palette_size() { return kPalette.size(); }

Ticks nice_ticks(double lo, double hi, int target, bool fixed) {
  PIANOLA_CHECK(std::isfinite(lo) && std::isfinite(hi) && lo <= hi && target >= 1);
  if (hi - lo <= std::max(std::fabs(lo), std::fabs(hi)) * 1e-12) {
    const double pad = lo == 0 ? 1 : std::fabs(lo) * 0.1;
    lo -= pad;
    hi += pad;
  }
  Ticks t;
  t.step = nice_step((hi - lo) / target);
  t.lo = fixed ? lo : std::floor(lo / t.step + 1e-9) * t.step;
  t.hi = fixed ? hi : std::ceil(hi / t.step - 1e-9) * t.step;
  // Multiples of the step as integers times the step, so that no error accumulates.
  const double first = std::ceil(t.lo / t.step - 1e-9), last = std::floor(t.hi / t.step + 1e-9);
  for (double k = first; k <= last; ++k) {
    const double v = k * t.step;
    t.values.push_back(std::fabs(v) < t.step * 1e-9 ? 0.0 : v);
  }
  label_ticks(t);
  return t;
}

Result<Canvas> draw_line_chart(const std::vector<Series>& series, const ChartOptions& o) {
  PIANOLA_RETURN_IF_ERROR(check_inputs(series, o));
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : series)
    for (const auto& p : s.points) {
      x0 = std::min(x0, p.x);
      x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y);
      y1 = std::max(y1, p.y);
    }

  Layout l;
  l.scale = std::max(1, std::min(o.width / 450, o.height / 280));
  const int s = l.scale, pad = 6 * s;
  l.tick_len = 3 * s;
  l.pad = pad;
  const int title_h = o.title.empty() ? 0 : text_height(s + 1) + 2 * pad;
  const int xlabel_h = o.xlabel.empty() ? pad : text_height(s) + 2 * pad;
  const int ylabel_w = o.ylabel.empty() ? 0 : text_height(s) + pad;
  const int top = std::max(title_h, pad * 2);
  const int bottom = l.tick_len + 2 * s + text_height(s) + pad + xlabel_h;
  // The y ticks first (their labels set the left margin); the plot height does not depend on them.
  const int plot_h = o.height - top - bottom;
  const Ticks yt = o.ymin ? nice_ticks(*o.ymin, *o.ymax, std::max(2, plot_h / (24 * s)), true)
                          : nice_ticks(y0, y1, std::max(2, plot_h / (24 * s)), false);
  int ytick_w = 0;
  for (const auto& label : yt.labels) ytick_w = std::max(ytick_w, text_width(label, s));
  const int left = pad + ylabel_w + ytick_w + s * 2 + l.tick_len;

  const auto groups = groups_of(series);
  const size_t max_chars = 24;
  int legend_w = 0;
  for (const auto& g : groups) legend_w = std::max(legend_w, text_width(shortened(g, max_chars), s));
  legend_w += 8 * s + 3 * 4 * s;  // swatch and padding
  const int right = pad + legend_w + pad;
  l.plot = {left, top, o.width - left - right, plot_h};
  if (l.plot.width < 60 || l.plot.height < 40)
    return invalid_argument("plot size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                            " leaves no room for the plot next to its labels and legend; make it larger");
  l.legend_x = l.plot.x + l.plot.width + pad;
  const Ticks xt = nice_ticks(x0, x1, std::max(2, l.plot.width / (40 * s)), false);

  Canvas c(o.width, o.height, kBackground);
  draw_axes(c, l, xt, yt);
  // the lines, clipped to the plot area
  c.set_clip(l.plot);
  for (const auto& se : series) {
    const size_t g = static_cast<size_t>(std::find(groups.begin(), groups.end(), se.group) - groups.begin());
    draw_series(c, se, palette_color(g), l.plot, xt, yt, s);
  }
  c.reset_clip();
  draw_labels(c, l, o);
  draw_legend(c, groups, l, max_chars);
  return c;
}

}  // namespace pianola::plot
