#include "common/config.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <system_error>

namespace pianola::config {
namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_key_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || is_digit(c) || c == '_' || c == '.' || c == '-';
}
bool is_control(char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

// A value as shown in a message: control characters escaped (so that the message stays one line),
// long values cut.
std::string shown(std::string_view v) {
  constexpr size_t kMax = 120;
  std::string out;
  for (size_t i = 0; i < v.size() && i < kMax; ++i) {
    const char c = v[i];
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c == '\r') {
      out += "\\r";
    } else if (is_control(c)) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += buf;
    } else {
      out += c;
    }
  }
  if (v.size() > kMax) out += "...";
  return out;
}

Status parse_error(const Spec& spec, std::string_view value) {
  return invalid_argument("config key '" + spec.key + "' = '" + shown(value) + "': expected " + expected(spec));
}

Status range_error(const Spec& spec, const std::string& value) {
  return invalid_argument(spec.key + " = " + shown(value) + " is out of range: expected " + expected(spec));
}

// An optional '-' and at least one digit.
bool plain_integer(std::string_view v) {
  const size_t start = (!v.empty() && v[0] == '-') ? 1 : 0;
  return v.size() > start && std::all_of(v.begin() + static_cast<std::ptrdiff_t>(start), v.end(), is_digit);
}

// [-](digits[.digits]|.digits)[(e|E)[+-]digits]
bool plain_decimal(std::string_view v) {
  size_t i = 0;
  const size_t n = v.size();
  auto digits = [&] {
    const size_t from = i;
    while (i < n && is_digit(v[i])) ++i;
    return i - from;
  };
  if (i < n && v[i] == '-') ++i;
  size_t mantissa = digits();
  if (i < n && v[i] == '.') {
    ++i;
    mantissa += digits();
  }
  if (mantissa == 0) return false;
  if (i < n && (v[i] == 'e' || v[i] == 'E')) {
    ++i;
    if (i < n && (v[i] == '+' || v[i] == '-')) ++i;
    if (digits() == 0) return false;
  }
  return i == n;
}

std::string bound_text(const Spec& spec, double v) { return format_double(v, spec.format); }

bool in_range(const Range& r, double v) {
  if (std::isnan(v)) return r.allow_nonfinite;
  if (r.min_open ? !(v > r.min) : !(v >= r.min)) return false;
  if (r.max_open ? !(v < r.max) : !(v <= r.max)) return false;
  return true;
}

size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string prefix_list() {
  std::string s;
  for (const ConfigPrefix& p : kConfigPrefixes) s += (s.empty() ? "" : ", ") + std::string(p.prefix);
  return s;
}

}  // namespace

Status check_job_config_key(std::string_view key) {
  if (key.empty() || !std::all_of(key.begin(), key.end(), is_key_char)) {
    return invalid_argument("config key '" + shown(key) +
                            "' is not a valid key: keys use only letters, digits, '_', '.' and '-'");
  }
  const size_t dot = key.find('.');
  if (dot == std::string_view::npos || dot == 0) {
    return invalid_argument("config key '" + std::string(key) + "' has no prefix (known prefixes: " + prefix_list() +
                            ")");
  }
  const std::string_view prefix = key.substr(0, dot + 1);
  std::vector<std::string> known;
  for (const ConfigPrefix& p : kConfigPrefixes) {
    if (p.prefix == prefix) {
      if (p.in_job_config) return {};
      return invalid_argument("config key '" + std::string(key) + "' is not a job setting: " + std::string(prefix) +
                              " keys belong to " + std::string(p.owner));
    }
    known.emplace_back(p.prefix);
  }
  const std::string near = nearest(prefix, known);
  return invalid_argument("config key '" + std::string(key) + "' has an unknown prefix '" + std::string(prefix) +
                          "' (" + (near.empty() ? "" : "did you mean '" + near + "'? ") +
                          "known prefixes: " + prefix_list() + ")");
}

Status check_value_text(std::string_view key, std::string_view value) {
  const bool surrounded = !value.empty() && (is_space(value.front()) || is_space(value.back()));
  if (surrounded || std::any_of(value.begin(), value.end(), is_control)) {
    return invalid_argument("config key '" + std::string(key) + "' = '" + shown(value) +
                            "': a value has no leading or trailing spaces and no control characters");
  }
  return {};
}

std::string expected(const Spec& spec) {
  switch (spec.kind) {
    case Kind::kBool:
      return "true or false";
    case Kind::kInt:
    case Kind::kInt64:
      return "a whole number in [" + std::to_string(spec.int_min) + ", " + std::to_string(spec.int_max) + "]";
    case Kind::kUint64:
      return "a whole number in [" + std::to_string(spec.uint_min) + ", " + std::to_string(spec.uint_max) + "]";
    case Kind::kDouble: {
      const Range& r = spec.range;
      std::string s = r.allow_nonfinite ? "a decimal number (or inf, -inf, nan)" : "a finite decimal number";
      const bool lo = std::isfinite(r.min), hi = std::isfinite(r.max);
      if (lo && hi) {
        s += std::string(" in ") + (r.min_open ? "(" : "[") + bound_text(spec, r.min) + ", " + bound_text(spec, r.max) +
             (r.max_open ? ")" : "]");
      } else if (lo) {
        s += std::string(r.min_open ? " > " : " >= ") + bound_text(spec, r.min);
      } else if (hi) {
        s += std::string(r.max_open ? " < " : " <= ") + bound_text(spec, r.max);
      }
      return s;
    }
    case Kind::kString:
      return "text without leading or trailing spaces or control characters";
    case Kind::kChoice: {
      std::string s = "one of ";
      for (size_t i = 0; i < spec.choices.size(); ++i) s += (i ? ", " : "") + spec.choices[i];
      return s;
    }
  }
  return "";
}

Result<bool> parse_bool(const Spec& spec, std::string_view value) {
  if (value == "true") return true;
  if (value == "false") return false;
  return parse_error(spec, value);
}

Result<int64_t> parse_int(const Spec& spec, std::string_view value) {
  int64_t v = 0;
  if (!plain_integer(value)) return parse_error(spec, value);
  const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (ec != std::errc() || ptr != value.data() + value.size()) return parse_error(spec, value);  // overflow
  PIANOLA_RETURN_IF_ERROR(check_int(spec, v));
  return v;
}

Result<uint64_t> parse_uint(const Spec& spec, std::string_view value) {
  uint64_t v = 0;
  if (!plain_integer(value) || value[0] == '-') return parse_error(spec, value);
  const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (ec != std::errc() || ptr != value.data() + value.size()) return parse_error(spec, value);
  PIANOLA_RETURN_IF_ERROR(check_uint(spec, v));
  return v;
}

Result<double> parse_double(const Spec& spec, std::string_view value) {
  double v = 0;
  if (spec.range.allow_nonfinite && (value == "inf" || value == "-inf" || value == "nan")) {
    v = value == "nan" ? std::nan("") : (value == "inf" ? HUGE_VAL : -HUGE_VAL);
  } else {
    if (!plain_decimal(value)) return parse_error(spec, value);
    // strtod (locale "C": pianola never calls setlocale) after the grammar check above, which has
    // already refused what strtod would also take: spaces, hex, inf, nan.
    const std::string text(value);
    char* end = nullptr;
    errno = 0;
    v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size() || !std::isfinite(v)) return parse_error(spec, value);  // 1e999
  }
  if (!in_range(spec.range, v)) return range_error(spec, std::string(value));
  return v;
}

Result<std::string> parse_string(const Spec& spec, std::string_view value) {
  const bool surrounded = !value.empty() && (is_space(value.front()) || is_space(value.back()));
  if (surrounded || std::any_of(value.begin(), value.end(), is_control)) return parse_error(spec, value);
  if (spec.kind == Kind::kChoice && std::find(spec.choices.begin(), spec.choices.end(), value) == spec.choices.end())
    return parse_error(spec, value);
  return std::string(value);
}

Status check_int(const Spec& spec, int64_t v) {
  if (v < spec.int_min || v > spec.int_max) return range_error(spec, std::to_string(v));
  return {};
}

Status check_uint(const Spec& spec, uint64_t v) {
  if (v < spec.uint_min || v > spec.uint_max) return range_error(spec, std::to_string(v));
  return {};
}

Status check_double(const Spec& spec, double v) {
  if (!in_range(spec.range, v) || (!spec.range.allow_nonfinite && !std::isfinite(v)))
    return range_error(spec, format_double(v, spec.format));
  return {};
}

Status check_string(const Spec& spec, const std::string& v) {
  auto r = parse_string(spec, v);
  return r.ok() ? Status()
                : invalid_argument(spec.key + " = '" + shown(v) + "' is not valid: expected " + expected(spec));
}

std::string format_double(double v, DoubleFormat format) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  if (format == DoubleFormat::kSignificant17) {
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
  }
  // Shortest form that reads back to the same double.
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  PIANOLA_CHECK(ec == std::errc(), "to_chars of a finite double needs less than 64 bytes");
  return std::string(buf, ptr);
}

Result<int64_t> config_int(const KeyValues& kv, std::string_view key, int64_t fallback, int64_t min, int64_t max) {
  PIANOLA_CHECK(min <= max && fallback >= min && fallback <= max, "config_int: the fallback must be within the bounds");
  const auto it = kv.find(std::string(key));
  if (it == kv.end()) return fallback;
  Spec s(std::string(key), Kind::kInt64);
  s.int_min = min;
  s.int_max = max;
  return parse_int(s, it->second);
}

Result<double> config_double(const KeyValues& kv, std::string_view key, double fallback, Range range) {
  const auto it = kv.find(std::string(key));
  if (it == kv.end()) return fallback;
  Spec s(std::string(key), Kind::kDouble);
  s.range = range;
  return parse_double(s, it->second);
}

Result<bool> config_bool(const KeyValues& kv, std::string_view key, bool fallback) {
  const auto it = kv.find(std::string(key));
  if (it == kv.end()) return fallback;
  return parse_bool(Spec(std::string(key), Kind::kBool), it->second);
}

Status unknown_key(std::string_view key, std::string_view prefix, const std::vector<std::string>& known) {
  std::string names;
  for (const std::string& k : known) names += (names.empty() ? "" : ", ") + k.substr(prefix.size());
  const std::string near = nearest(key, known);
  return invalid_argument("unknown config key '" + shown(key) + "' (" +
                          (near.empty() ? "" : "did you mean '" + near + "'? ") + std::string(prefix) +
                          " keys: " + names + ")");
}

std::string nearest(std::string_view word, const std::vector<std::string>& candidates) {
  // Close enough to be a typo: a third of the word's length, at least one edit and at most three.
  const size_t limit = std::clamp<size_t>(word.size() / 3, 1, 3);
  std::string best;
  size_t best_d = limit + 1;
  for (const std::string& c : candidates) {
    const size_t d = edit_distance(word, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  if (!best.empty() || word.empty() || word.back() == '.') return best;
  // A key cut short ("task.energy" for "task.energy_coef"): the one candidate it begins.
  for (const std::string& c : candidates) {
    if (c.size() > word.size() && c.compare(0, word.size(), word) == 0) {
      if (!best.empty()) return "";
      best = c;
    }
  }
  return best;
}

}  // namespace pianola::config
