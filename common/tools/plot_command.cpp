// `pianola plot`: a PNG line chart of CSV columns (learning curves: F1 against env steps or wall
// time, one line per run, coloured by condition), drawn by common/plot; no Python at run time.
#include <cmath>
#include <cstdio>
#include <string>

#include "common/checkpoint/archive.h"
#include "common/cli/args.h"
#include "common/plot/chart.h"
#include "common/plot/csv.h"
#include "common/plot/png.h"
#include "common/tools/commands.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola plot --csv FILE --x COLUMN --y COLUMN [--series COLUMN] [--group COLUMN]\n"
    "                    [--title TEXT] [--xlabel TEXT] [--ylabel TEXT] [--ymin V --ymax V]\n"
    "                    [--width 900 --height 560] --out FILE.png\n"
    "\n"
    "Draws one line per value of the series column (default run) through the rows' (x, y) points, sorted\n"
    "by x; lines of one group (default: the series itself) share a colour and a legend entry. The CSV\n"
    "needs a header row; x and y cells must be plain numbers. The PNG is written atomically.\n";

const std::vector<FlagSpec> kFlags = {
    {"csv", true, "the CSV file (header row required)"},
    {"x", true, "column of the x values (e.g. env_steps, wall_s)"},
    {"y", true, "column of the y values (e.g. eval_f1)"},
    {"series", true, "column whose value names a line (default run)"},
    {"group", true, "column that colours the lines, one legend entry per value (default: the series)"},
    {"title", true, "title (default: 'Y vs X')"},
    {"xlabel", true, "x axis label (default: the x column)"},
    {"ylabel", true, "y axis label (default: the y column)"},
    {"ymin", true, "fixed y range, with --ymax (e.g. 0 and 1 for F1)"},
    {"ymax", true, "fixed y range, with --ymin"},
    {"width", true, "pixels, 240..8000 (default 900)"},
    {"height", true, "pixels, 160..8000 (default 560)"},
    {"out", true, "the PNG file to write"},
    {"help", false, "show this help"},
};

int fail(const Status& st) {
  std::fprintf(stderr, "pianola plot: %s\n", st.message().c_str());
  return 1;
}

int usage_error(const std::string& message) {
  std::fprintf(stderr, "pianola plot: %s\n%s", message.c_str(), kUsage);
  return 2;
}

// One series per value of the series column, in order of first appearance; a series whose rows name
// two groups is an error naming both lines.
Result<std::vector<plot::Series>> make_series(const plot::CsvColumns& csv, const std::string& path,
                                              const std::string& series_column, const std::string& group_column) {
  std::vector<plot::Series> out;
  std::vector<int> first_line;
  const auto& names = csv.text[0];
  const auto& groups = csv.text[1];
  for (size_t row = 0; row < names.size(); ++row) {
    size_t i = 0;
    while (i < out.size() && out[i].label != names[row]) ++i;
    if (i == out.size()) {
      out.push_back({names[row], groups[row], {}});
      first_line.push_back(csv.lines[row]);
    } else if (out[i].group != groups[row]) {
      return invalid_argument(path + ":" + std::to_string(csv.lines[row]) + ": column '" + group_column +
                              "': " + series_column + " '" + names[row] + "' is in group '" + groups[row] +
                              "' here but '" + out[i].group + "' on line " + std::to_string(first_line[i]) +
                              "; a series needs one group (pick another --group or --series)");
    }
    out[i].points.push_back({csv.numbers[0][row], csv.numbers[1][row]});
  }
  return out;
}

int run_plot(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 2, kFlags, false);
  if (!args.ok()) return usage_error(args.status().message());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return 0;
  }
  if (!args->positionals().empty()) return usage_error("unexpected argument '" + args->positionals()[0] + "'");
  for (const char* required : {"csv", "x", "y", "out"})
    if (!args->has(required)) return usage_error("give --" + std::string(required));
  const std::string path = *args->get("csv"), out = *args->get("out");
  const std::string x = *args->get("x"), y = *args->get("y");
  const std::string series_column = args->get_or("series", "run");
  const std::string group_column = args->get_or("group", series_column);

  plot::ChartOptions options;
  options.title = args->get_or("title", y + " vs " + x);
  options.xlabel = args->get_or("xlabel", x);
  options.ylabel = args->get_or("ylabel", y);
  auto width = args->get_int("width", options.width, 240, 8000);
  if (!width.ok()) return usage_error(width.status().message());
  auto height = args->get_int("height", options.height, 160, 8000);
  if (!height.ok()) return usage_error(height.status().message());
  options.width = static_cast<int>(*width);
  options.height = static_cast<int>(*height);
  if (args->has("ymin") != args->has("ymax")) return usage_error("give --ymin and --ymax together");
  if (args->has("ymin")) {
    auto lo = args->get_double("ymin", 0), hi = args->get_double("ymax", 1);
    if (!lo.ok()) return usage_error(lo.status().message());
    if (!hi.ok()) return usage_error(hi.status().message());
    if (!(std::isfinite(*lo) && std::isfinite(*hi) && *lo < *hi))
      return usage_error("--ymin must be below --ymax (finite numbers)");
    options.ymin = *lo;
    options.ymax = *hi;
  }

  auto csv = plot::read_csv_columns(path, {series_column, group_column}, {x, y});
  if (!csv.ok()) return fail(csv.status());
  if (csv->lines.empty()) return fail(invalid_argument(path + ": no data rows after the header; nothing to plot"));
  auto series = make_series(*csv, path, series_column, group_column);
  if (!series.ok()) return fail(series.status());
  auto canvas = plot::draw_line_chart(*series, options);
  if (!canvas.ok()) return fail(canvas.status().with_context(path));
  const std::vector<uint8_t> png = plot::encode_png(*canvas);
  const Status written = write_file_atomic(out, png);
  if (!written.ok()) return fail(written);
  std::printf("wrote %s: %dx%d, %zu series, %zu points\n", out.c_str(), options.width, options.height, series->size(),
              csv->lines.size());
  return 0;
}

}  // namespace

Command plot_command() { return {"plot", "draw CSV columns as a PNG line chart (learning curves)", &run_plot}; }

}  // namespace pianola
