// Typed "key = value" config (STYLE.md point 5): one strict parser and one canonical printer for
// every component's config struct (actors/env/config.h, learner/droq_config.h, ...), so that a
// key means the same thing, and a typo is the same error, wherever a job's config is read.
//
// A component describes its struct once, one line per field (key, type, bounds), as a Table<T>:
//
//   config::Table<DroqConfig> table({"droq."}, {
//       config::int_field<DroqConfig>("droq.hidden", &DroqConfig::hidden, 1, 65536),
//       config::double_field<DroqConfig>("droq.lr", &DroqConfig::lr, config::above(0)),
//   });
//
// and gets from it strict parsing (Table::apply), canonical formatting (Table::to_key_values) and
// range checks of a struct built in code (Table::check). The rules, the same for every table:
//   - bools are exactly `true` or `false`;
//   - whole numbers are plain decimals: an optional '-' and digits (no '+', spaces, hex, exponent);
//   - real numbers are plain decimals, [-](digits[.digits]|.digits)[e[+-]digits]: no spaces, hex,
//     `inf` or `nan` (unless the field allows non-finite values, then exactly inf, -inf or nan), and
//     no value that overflows to infinity;
//   - strings have no leading or trailing whitespace and no control characters; a choice field's
//     value is one of its names;
//   - every whole-number field has an upper bound (sizes especially: a capacity of 1e12 is a typo,
//     not a request);
//   - a key under a table's prefix that is not one of its fields is an error naming the key and the
//     nearest field.
// Errors are invalid_argument, one line, naming the key, the value and what is expected, e.g.
//   config key 'droq.replay_capacity' = '1e12': expected a whole number in [1, 100000000]
//   droq.dropout = 1.5 is out of range: expected a finite decimal number in [0, 1)
//
// A job's whole config is checked as well: every key must be well formed (letters, digits, '_',
// '.', '-'), its value free of surrounding whitespace and control characters, and its prefix one of
// kConfigPrefixes (one explicit list, STYLE.md point 3): check_job_config_key, check_value_text.
//
// Thread safety: everything here is pure; a Table is immutable once built.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "common/status.h"

namespace pianola::config {

using KeyValues = std::map<std::string, std::string>;

// ---------------------------------------------------------------------------------------------
// The prefixes a config key may have.

struct ConfigPrefix {
  std::string_view prefix;  // with its dot, e.g. "droq."
  std::string_view owner;   // who reads these keys, for messages and readers
  bool in_job_config;       // may a job's config (--config, --set, JobSpec::config) carry it?
};

// Every prefix in use, one line each ("<prefix> keys belong to <owner>"). A new component's config
// adds its prefix here.
inline constexpr std::array<ConfigPrefix, 7> kConfigPrefixes = {{
    {"scene.", "the env's scene (actors/env/config.h)", true},
    {"task.", "the env's task (actors/env/config.h)", true},
    {"learner.", "the learner service: learner.algorithm (learner/registry.h)", true},
    {"droq.", "the DroQ learner (learner/droq_config.h)", true},
    {"bc.", "the behaviour-cloning (DAgger student) learner (learner/bc_config.h)", true},
    {"dagger.", "DAgger collection: the expert, its floor, the target (common/dagger_config.h)", true},
    {"job.", "the scheduler, which sends them with each lease (give --steps or --target-f1 instead)", false},
}};

// Ok when `key` is well formed ([A-Za-z0-9_.-]+) and its prefix is one of kConfigPrefixes with
// in_job_config. Else invalid_argument naming the key, e.g. "config key 'drq.lr' has an unknown
// prefix 'drq.' (did you mean 'droq.'? known prefixes: scene., task., learner., droq., bc., dagger., job.)". The
// component tables check the keys under their own prefixes.
Status check_job_config_key(std::string_view key);
// Ok when `value` has no leading or trailing whitespace and no control characters (what a
// "key = value" line carries back unchanged, common/checkpoint/archive.h), else the error naming `key`.
Status check_value_text(std::string_view key, std::string_view value);

// ---------------------------------------------------------------------------------------------
// One field: its key, type and the values it accepts.

enum class Kind { kBool, kInt, kInt64, kUint64, kDouble, kString, kChoice };

// How a double is printed. kShortest: the shortest text that reads back to the same double
// (std::to_chars: 0.0025, 3e-04, 1e-08). kSignificant17: printf "%.17g" (0.0050000000000000001), what the
// env's keys always printed; kept so that configs and checkpoints written before are byte-identical.
enum class DoubleFormat { kShortest, kSignificant17 };

// Bounds of a double field; an infinite bound is no bound. Non-finite values are refused unless
// allow_nonfinite.
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false, max_open = false;  // exclusive bounds
  bool allow_nonfinite = false;
};
inline Range finite() { return {}; }
inline Range at_least(double lo) { return {lo, std::numeric_limits<double>::infinity(), false, false, false}; }
inline Range above(double lo) { return {lo, std::numeric_limits<double>::infinity(), true, false, false}; }
inline Range closed(double lo, double hi) { return {lo, hi, false, false, false}; }      // [lo, hi]
inline Range half_open(double lo, double hi) { return {lo, hi, false, true, false}; }    // [lo, hi)
inline Range open_closed(double lo, double hi) { return {lo, hi, true, false, false}; }  // (lo, hi]

struct Spec {
  std::string key;  // the whole key, e.g. "droq.hidden"
  Kind kind = Kind::kString;
  int64_t int_min = 0, int_max = 0;     // kInt, kInt64: [int_min, int_max]
  uint64_t uint_min = 0, uint_max = 0;  // kUint64: [uint_min, uint_max]
  Range range;                          // kDouble
  DoubleFormat format = DoubleFormat::kShortest;
  std::vector<std::string> choices;  // kChoice

  Spec(std::string k, Kind t) : key(std::move(k)), kind(t) {}
};

// What `spec` accepts, for messages: "true or false", "a whole number in [1, 65536]", "a finite
// decimal number > 0", "one of ot, none", "text without surrounding spaces or control characters".
std::string expected(const Spec& spec);

// Parsing one value (syntax and bounds); errors as described at the top.
Result<bool> parse_bool(const Spec& spec, std::string_view value);
Result<int64_t> parse_int(const Spec& spec, std::string_view value);  // kInt, kInt64
Result<uint64_t> parse_uint(const Spec& spec, std::string_view value);
Result<double> parse_double(const Spec& spec, std::string_view value);
Result<std::string> parse_string(const Spec& spec, std::string_view value);  // kString; kChoice: one of its names

// Bounds of a value held in a struct (Table::check): "droq.threads = 0 is out of range: expected ...".
Status check_int(const Spec& spec, int64_t v);
Status check_uint(const Spec& spec, uint64_t v);
Status check_double(const Spec& spec, double v);
Status check_string(const Spec& spec, const std::string& v);

// Canonical text of a value.
inline std::string format_bool(bool v) { return v ? "true" : "false"; }
std::string format_double(double v, DoubleFormat format);

// One key read on its own, strictly, for a component that needs one value of another's table (the
// actor reads droq.warmup_steps): `fallback` when the key is absent, else the parsed value or the
// error naming the key.
Result<int64_t> config_int(const KeyValues& kv, std::string_view key, int64_t fallback, int64_t min, int64_t max);
Result<double> config_double(const KeyValues& kv, std::string_view key, double fallback, Range range);
Result<bool> config_bool(const KeyValues& kv, std::string_view key, bool fallback);

// "unknown config key 'droq.hiden' (did you mean 'droq.hidden'? droq. keys: hidden, layers, ...)".
Status unknown_key(std::string_view key, std::string_view prefix, const std::vector<std::string>& known);
// The candidate nearest to `word` by edit distance when it is close enough to be a typo, else the
// one candidate that `word` begins (a key cut short), else "".
std::string nearest(std::string_view word, const std::vector<std::string>& candidates);

// ---------------------------------------------------------------------------------------------
// A struct's fields.

template <class T>
struct Field {
  Spec spec;
  std::function<std::string(const T&)> format;
  std::function<Status(T&, std::string_view value)> parse;  // parses, checks and sets
  std::function<Status(const T&)> check;                    // the bounds of the value in a struct
};

// Field builders. `ref` names the field of a T, for const and non-const alike: a pointer to a member
// (&DroqConfig::hidden), a member of a member (nested(&EnvSettings::task, &TaskConfig::ot_delta)), or
// any callable giving a reference ([](auto& c) -> auto& { return c.hidden; }).

template <class Outer, class Inner>
struct Nested {
  Outer outer;
  Inner inner;
  template <class T>
  auto& operator()(T& t) const {
    return (t.*outer).*inner;
  }
};
template <class Outer, class Inner>
Nested<Outer, Inner> nested(Outer outer, Inner inner) {
  return {outer, inner};
}

template <class T, class Ref>
Field<T> bool_field(std::string key, Ref ref) {
  Spec s(std::move(key), Kind::kBool);
  return {s, [ref](const T& t) { return format_bool(std::invoke(ref, t)); },
          [ref, s](T& t, std::string_view v) -> Status {
            auto b = parse_bool(s, v);
            if (!b.ok()) return b.status();
            std::invoke(ref, t) = *b;
            return {};
          },
          [](const T&) { return Status(); }};
}

// An int or int64_t member, in [min, max].
template <class T, class Ref>
Field<T> int_field(std::string key, Ref ref, int64_t min, int64_t max) {
  using M = std::remove_reference_t<decltype(std::invoke(ref, std::declval<T&>()))>;
  static_assert(std::is_same_v<M, int> || std::is_same_v<M, int64_t>, "int_field: the member must be int or int64_t");
  Spec s(std::move(key), std::is_same_v<M, int> ? Kind::kInt : Kind::kInt64);
  s.int_min = min;
  s.int_max = max;
  PIANOLA_CHECK(min <= max && min >= std::numeric_limits<M>::min() && max <= std::numeric_limits<M>::max(),
                "int_field: bounds must be ordered and fit the member");
  return {s, [ref](const T& t) { return std::to_string(std::invoke(ref, t)); },
          [ref, s](T& t, std::string_view v) -> Status {
            auto i = parse_int(s, v);
            if (!i.ok()) return i.status();
            std::invoke(ref, t) = static_cast<M>(*i);
            return {};
          },
          [ref, s](const T& t) { return check_int(s, std::invoke(ref, t)); }};
}

template <class T, class Ref>
Field<T> uint_field(std::string key, Ref ref, uint64_t min, uint64_t max) {
  using M = std::remove_reference_t<decltype(std::invoke(ref, std::declval<T&>()))>;
  static_assert(std::is_same_v<M, uint64_t>, "uint_field: the member must be uint64_t");
  Spec s(std::move(key), Kind::kUint64);
  s.uint_min = min;
  s.uint_max = max;
  PIANOLA_CHECK(min <= max, "uint_field: bounds must be ordered");
  return {s, [ref](const T& t) { return std::to_string(std::invoke(ref, t)); },
          [ref, s](T& t, std::string_view v) -> Status {
            auto u = parse_uint(s, v);
            if (!u.ok()) return u.status();
            std::invoke(ref, t) = *u;
            return {};
          },
          [ref, s](const T& t) { return check_uint(s, std::invoke(ref, t)); }};
}

template <class T, class Ref>
Field<T> double_field(std::string key, Ref ref, Range range, DoubleFormat format = DoubleFormat::kShortest) {
  Spec s(std::move(key), Kind::kDouble);
  s.range = range;
  s.format = format;
  return {s, [ref, format](const T& t) { return format_double(std::invoke(ref, t), format); },
          [ref, s](T& t, std::string_view v) -> Status {
            auto d = parse_double(s, v);
            if (!d.ok()) return d.status();
            std::invoke(ref, t) = *d;
            return {};
          },
          [ref, s](const T& t) { return check_double(s, std::invoke(ref, t)); }};
}

// A std::string member; with `choices`, one of them.
template <class T, class Ref>
Field<T> string_field(std::string key, Ref ref, std::vector<std::string> choices = {}) {
  Spec s(std::move(key), choices.empty() ? Kind::kString : Kind::kChoice);
  s.choices = std::move(choices);
  return {s, [ref](const T& t) { return std::string(std::invoke(ref, t)); },
          [ref, s](T& t, std::string_view v) -> Status {
            auto str = parse_string(s, v);
            if (!str.ok()) return str.status();
            std::invoke(ref, t) = std::move(str).value();
            return {};
          },
          [ref, s](const T& t) { return check_string(s, std::invoke(ref, t)); }};
}

// An enum member printed as one of `names` (name, value), e.g. task.reward: {"ot", kOptimalTransport}.
template <class T, class E, class Ref>
Field<T> enum_field(std::string key, Ref ref, std::vector<std::pair<std::string, E>> names) {
  Spec s(std::move(key), Kind::kChoice);
  for (const auto& n : names) s.choices.push_back(n.first);
  return {s,
          [ref, names](const T& t) {
            for (const auto& [name, value] : names)
              if (value == std::invoke(ref, t)) return name;
            return std::string();  // a value without a name: an empty choice, refused when read back
          },
          [ref, s, names](T& t, std::string_view v) -> Status {
            auto str = parse_string(s, v);
            if (!str.ok()) return str.status();
            for (const auto& [name, value] : names)
              if (name == *str) std::invoke(ref, t) = value;
            return {};
          },
          [ref, s, names](const T& t) {
            for (const auto& n : names)
              if (n.second == std::invoke(ref, t)) return Status();
            return invalid_argument(s.key + " holds a value without a name: expected " + expected(s));
          }};
}

// ---------------------------------------------------------------------------------------------
// A struct's table: the fields under one or more prefixes.

template <class T>
class Table {
 public:
  // `prefixes` (e.g. {"scene.", "task."}) are the keys this table owns; every field's key has one.
  Table(std::vector<std::string> prefixes, std::vector<Field<T>> fields)
      : prefixes_(std::move(prefixes)), fields_(std::move(fields)) {
    for (const Field<T>& f : fields_)
      PIANOLA_CHECK(prefix_of(f.spec.key) != nullptr, "a field outside its table's prefixes");
  }

  const std::vector<std::string>& prefixes() const { return prefixes_; }
  const std::vector<Field<T>>& fields() const { return fields_; }

  // Every field, canonical text, by key.
  KeyValues to_key_values(const T& value) const {
    KeyValues kv;
    for (const Field<T>& f : fields_) kv[f.spec.key] = f.format(value);
    return kv;
  }

  // Applies the keys of `kv` under this table's prefixes to `out`; other keys are ignored (a
  // checkpoint's whole metadata may be passed). Stops at the first error (keys in order).
  Status apply(const KeyValues& kv, T& out) const {
    for (const auto& [key, value] : kv) {
      const std::string* prefix = prefix_of(key);
      if (prefix == nullptr) continue;
      const Field<T>* field = find(key);
      if (field == nullptr) return unknown_key(key, *prefix, names_under(*prefix));
      PIANOLA_RETURN_IF_ERROR(field->parse(out, value));
    }
    return {};
  }

  // The first field of `value` out of bounds, in table order.
  Status check(const T& value) const {
    for (const Field<T>& f : fields_) PIANOLA_RETURN_IF_ERROR(f.check(value));
    return {};
  }

  const Field<T>* find(std::string_view key) const {
    for (const Field<T>& f : fields_)
      if (f.spec.key == key) return &f;
    return nullptr;
  }

 private:
  const std::string* prefix_of(std::string_view key) const {
    for (const std::string& p : prefixes_)
      if (key.substr(0, p.size()) == p) return &p;
    return nullptr;
  }
  std::vector<std::string> names_under(const std::string& prefix) const {
    std::vector<std::string> names;
    for (const Field<T>& f : fields_)
      if (f.spec.key.compare(0, prefix.size(), prefix) == 0) names.push_back(f.spec.key);
    return names;
  }

  std::vector<std::string> prefixes_;
  std::vector<Field<T>> fields_;
};

}  // namespace pianola::config
