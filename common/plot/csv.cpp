#include "common/plot/csv.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

namespace pianola::plot {
namespace {

std::string where(const std::string& what, int line) { return what + ":" + std::to_string(line); }

// The fields of one line (without its newline).
Result<std::vector<std::string>> split_fields(std::string_view line, const std::string& what, int line_no) {
  std::vector<std::string> fields;
  std::string field;
  size_t i = 0;
  while (true) {
    field.clear();
    if (i < line.size() && line[i] == '"') {
      const size_t open = i++;
      while (true) {
        if (i >= line.size())
          return invalid_argument(where(what, line_no) + ": the quote opened at column " + std::to_string(open + 1) +
                                  " is not closed (a field cannot span lines; close it with '\"')");
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field.push_back('"');
            i += 2;
            continue;
          }
          ++i;
          break;
        }
        field.push_back(line[i++]);
      }
      if (i < line.size() && line[i] != ',')
        return invalid_argument(where(what, line_no) + ": text after the closing quote at column " +
                                std::to_string(i + 1) + " (put a ',' after a quoted field)");
    } else {
      const size_t comma = line.find(',', i);
      const size_t end = comma == std::string_view::npos ? line.size() : comma;
      field.assign(line.substr(i, end - i));
      i = end;
    }
    fields.push_back(field);
    if (i >= line.size()) break;
    ++i;  // the comma
  }
  return fields;
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

Result<std::vector<size_t>> find_columns(const std::vector<std::string>& header, const std::vector<std::string>& names,
                                         const std::string& what) {
  std::vector<size_t> indices;
  for (const auto& name : names) {
    size_t found = header.size();
    for (size_t i = 0; i < header.size(); ++i) {
      if (header[i] != name) continue;
      if (found != header.size())
        return invalid_argument(where(what, 1) + ": column '" + name + "' appears twice in the header (fields " +
                                std::to_string(found + 1) + " and " + std::to_string(i + 1) + "); rename one of them");
      found = i;
    }
    if (found == header.size())
      return invalid_argument(where(what, 1) + ": no column '" + name + "' in the header (it has: " + join(header) +
                              "); name one of these");
    indices.push_back(found);
  }
  return indices;
}

Result<double> parse_number(const std::string& cell, const std::string& column, const std::string& what, int line) {
  double v = 0;
  const char* end = cell.data() + cell.size();
  const auto [ptr, ec] = std::from_chars(cell.data(), end, v);
  const std::string prefix = where(what, line) + ": column '" + column + "': '" + cell + "' ";
  if (cell.empty()) return invalid_argument(prefix + "is not a number (the cell is empty; fill it in or drop the row)");
  if (ec == std::errc::result_out_of_range) return invalid_argument(prefix + "is out of range for a double");
  if (ec != std::errc() || ptr != end) return invalid_argument(prefix + "is not a number");
  if (!std::isfinite(v)) return invalid_argument(prefix + "is not a finite number");
  return v;
}

}  // namespace

Result<CsvColumns> parse_csv_columns(std::string_view content, const std::string& what,
                                     const std::vector<std::string>& text_columns,
                                     const std::vector<std::string>& number_columns) {
  CsvColumns out;
  out.text.resize(text_columns.size());
  out.numbers.resize(number_columns.size());
  std::vector<std::string> header;
  std::vector<size_t> text_at, number_at;
  int line_no = 0;
  size_t at = 0;
  while (at < content.size()) {
    const size_t nl = content.find('\n', at);
    std::string_view line = content.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
    at = nl == std::string_view::npos ? content.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line_no > 1 && line.empty()) continue;
    auto fields = split_fields(line, what, line_no);
    if (!fields.ok()) return fields.status();
    if (line_no == 1) {
      header = std::move(*fields);
      auto t = find_columns(header, text_columns, what);
      if (!t.ok()) return t.status();
      auto n = find_columns(header, number_columns, what);
      if (!n.ok()) return n.status();
      text_at = std::move(*t);
      number_at = std::move(*n);
      continue;
    }
    if (fields->size() != header.size())
      return invalid_argument(where(what, line_no) + ": " + std::to_string(fields->size()) +
                              " fields, but the header has " + std::to_string(header.size()) + " (" + join(header) +
                              "); every row needs one field per column");
    for (size_t i = 0; i < text_at.size(); ++i) out.text[i].push_back((*fields)[text_at[i]]);
    for (size_t i = 0; i < number_at.size(); ++i) {
      auto v = parse_number((*fields)[number_at[i]], number_columns[i], what, line_no);
      if (!v.ok()) return v.status();
      out.numbers[i].push_back(*v);
    }
    out.lines.push_back(line_no);
  }
  if (line_no == 0)
    return invalid_argument(
        what + ": the file is empty; it needs a header row naming the columns (e.g. run,env_steps,eval_f1)");
  return out;
}

Result<CsvColumns> read_csv_columns(const std::string& path, const std::vector<std::string>& text_columns,
                                    const std::vector<std::string>& number_columns) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    const std::string m = "cannot read " + path + ": " + std::strerror(err);
    return err == ENOENT ? not_found(m) : internal_error(m);
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return internal_error("cannot read " + path + ": read error");
  return parse_csv_columns(buffer.str(), path, text_columns, number_columns);
}

}  // namespace pianola::plot
