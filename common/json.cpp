// The message printer is pianola's own, not nlohmann-json's (which reads status bodies, see
// common/scheduling/client.cpp). Measured on one 32-step TransitionBatch (2-core EPYC VM, 2026-12-16):
// nlohmann 3.11 stores every number as a double, so a float32 0.001f prints as 0.0010000000474974513;
// its output was 2.5x these bytes and building + dumping it took 2.8-4.9x this printer's time.
#include "common/json.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <type_traits>

namespace pianola {

std::string json_quote(const std::string& text) {
  std::string out = "\"";
  for (unsigned char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

namespace {

struct Out {
  std::string s;
  const JsonOptions& opt;
};

#define PIANOLA_JSON_PROTO(T) void put(Out& o, const T& v);
PIANOLA_MESSAGE_TYPES(PIANOLA_JSON_PROTO)
#undef PIANOLA_JSON_PROTO

void put(Out& o, bool v) { o.s += v ? "true" : "false"; }
void put(Out& o, const std::string& v) { o.s += json_quote(v); }

template <class V>
requires std::is_arithmetic_v<V>
void put(Out& o, V v) {
  if constexpr (std::is_floating_point_v<V>) {
    if (!std::isfinite(v)) {
      o.s += "null";  // JSON has no NaN/Inf
      return;
    }
    // The shortest text that reads back to the same value of the field's own type: a float32 0.001f
    // prints as 0.001, not as the double it widens to (0.0010000000474974513).
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    o.s.append(buf, r.ptr);
  } else {
    o.s += std::to_string(static_cast<std::conditional_t<std::is_signed_v<V>, long long, unsigned long long>>(v));
  }
}

template <class E>
requires std::is_enum_v<E>
void put(Out& o, E v) { o.s += std::to_string(static_cast<std::underlying_type_t<E>>(v)); }

template <class V>
void put(Out& o, const std::vector<V>& v) {
  o.s += "[";
  const size_t limit = o.opt.max_array < 0 ? v.size() : std::min(v.size(), static_cast<size_t>(o.opt.max_array));
  for (size_t i = 0; i < limit; ++i) {
    if (i) o.s += ",";
    put(o, v[i]);
  }
  if (limit < v.size()) o.s += (limit ? ",\"... " : "\"... ") + std::to_string(v.size() - limit) + " more\"";
  o.s += "]";
}

#define PIANOLA_JSON_FIELD(type, name)                 \
  o.s += first ? "\"" #name "\":" : ",\"" #name "\":"; \
  first = false;                                       \
  put(o, v.name);
#define PIANOLA_JSON_DEFINE(T)                         \
  void put(Out& o, const T& v) {                       \
    bool first = true;                                 \
    o.s += "{";                                        \
    PIANOLA_FIELDS_##T(PIANOLA_JSON_FIELD) o.s += "}"; \
  }
PIANOLA_MESSAGE_TYPES(PIANOLA_JSON_DEFINE)
#undef PIANOLA_JSON_DEFINE
#undef PIANOLA_JSON_FIELD

}  // namespace

std::string to_json(TypeId type, const void* plain, const JsonOptions& options) {
  Out o{{}, options};
  switch (type) {
#define PIANOLA_JSON_CASE(T)               \
  case TypeId::k##T:                       \
    put(o, *static_cast<const T*>(plain)); \
    break;
    PIANOLA_MESSAGE_TYPES(PIANOLA_JSON_CASE)
#undef PIANOLA_JSON_CASE
    case TypeId::kCount:
      break;
  }
  return o.s;
}

}  // namespace pianola
