#include "learner/droq_config.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <system_error>
#include <vector>

namespace pianola::learner {
namespace {

constexpr const char* kPrefix = "droq.";

std::string format_double(double v) {
  char buf[64];
  // Shortest form that reads back to the same double.
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, ptr) : std::string("nan");
}

Status parse_error(const std::string& key, const std::string& value, const char* expected) {
  return invalid_argument("config key '" + key + "' = '" + value + "': expected " + expected);
}

Status parse_value(const std::string& key, const std::string& value, int& out) {
  int v = 0;
  auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (value.empty() || ec != std::errc() || ptr != value.data() + value.size())
    return parse_error(key, value, "a whole number (int)");
  out = v;
  return {};
}

Status parse_value(const std::string& key, const std::string& value, int64_t& out) {
  int64_t v = 0;
  auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (value.empty() || ec != std::errc() || ptr != value.data() + value.size())
    return parse_error(key, value, "a whole number (int64)");
  out = v;
  return {};
}

Status parse_value(const std::string& key, const std::string& value, double& out) {
  // strtod accepts leading spaces, hex floats, "inf" and "nan": demand a plain finite decimal.
  if (value.empty() || value.find_first_not_of("0123456789+-.eE") != std::string::npos)
    return parse_error(key, value, "a finite decimal number");
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(value.c_str(), &end);
  if (end != value.c_str() + value.size() || errno == ERANGE || !std::isfinite(v))
    return parse_error(key, value, "a finite decimal number");
  out = v;
  return {};
}

Status parse_value(const std::string& key, const std::string& value, bool& out) {
  if (value == "true") {
    out = true;
  } else if (value == "false") {
    out = false;
  } else {
    return parse_error(key, value, "true or false");
  }
  return {};
}

std::string format_value(int v) { return std::to_string(v); }
std::string format_value(int64_t v) { return std::to_string(v); }
std::string format_value(double v) { return format_double(v); }
std::string format_value(bool v) { return v ? "true" : "false"; }

// One entry per field: its key (without the prefix), how to print it and how to parse it into a
// config. Adding a field to DroqConfig means adding one line here.
struct Field {
  const char* name;
  std::function<std::string(const DroqConfig&)> get;
  std::function<Status(DroqConfig&, const std::string& key, const std::string& value)> set;
};

#define PIANOLA_DROQ_FIELD(f)                                                                               \
  Field {                                                                                                   \
#f, [](const DroqConfig& c) { return format_value(c.f); }, [](DroqConfig & c, const std::string& k,     \
                                                                  const std::string&                        \
                                                                      v) { return parse_value(k, v, c.f); } \
  }

const std::vector<Field>& fields() {
  static const std::vector<Field> kFields = {
      PIANOLA_DROQ_FIELD(hidden),
      PIANOLA_DROQ_FIELD(layers),
      PIANOLA_DROQ_FIELD(dropout),
      PIANOLA_DROQ_FIELD(layer_norm),
      PIANOLA_DROQ_FIELD(num_critics),
      PIANOLA_DROQ_FIELD(lr),
      PIANOLA_DROQ_FIELD(adam_beta1),
      PIANOLA_DROQ_FIELD(adam_beta2),
      PIANOLA_DROQ_FIELD(adam_eps),
      PIANOLA_DROQ_FIELD(weight_decay),
      PIANOLA_DROQ_FIELD(batch_size),
      PIANOLA_DROQ_FIELD(discount),
      PIANOLA_DROQ_FIELD(tau),
      PIANOLA_DROQ_FIELD(init_temperature),
      PIANOLA_DROQ_FIELD(target_entropy_per_action),
      PIANOLA_DROQ_FIELD(log_std_min),
      PIANOLA_DROQ_FIELD(log_std_max),
      PIANOLA_DROQ_FIELD(warmup_steps),
      PIANOLA_DROQ_FIELD(replay_capacity),
      PIANOLA_DROQ_FIELD(updates_per_step),
      PIANOLA_DROQ_FIELD(threads),
      PIANOLA_DROQ_FIELD(cuda),
  };
  return kFields;
}
#undef PIANOLA_DROQ_FIELD

Status out_of_range(const char* field, const std::string& value, const char* expected) {
  return invalid_argument(std::string("droq.") + field + " = " + value + " is out of range: expected " + expected);
}

}  // namespace

std::map<std::string, std::string> DroqConfig::to_key_values() const {
  std::map<std::string, std::string> kv;
  for (const Field& f : fields()) kv[kPrefix + std::string(f.name)] = f.get(*this);
  return kv;
}

Result<DroqConfig> DroqConfig::from_key_values(const std::map<std::string, std::string>& kv) {
  DroqConfig c;
  const std::string prefix = kPrefix;
  for (const auto& [key, value] : kv) {
    if (key.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string name = key.substr(prefix.size());
    const Field* field = nullptr;
    for (const Field& f : fields())
      if (name == f.name) field = &f;
    if (field == nullptr) {
      std::string known;
      for (const Field& f : fields()) known += (known.empty() ? "" : ", ") + std::string(f.name);
      return invalid_argument("unknown config key '" + key + "' (droq keys: " + known + ")");
    }
    PIANOLA_RETURN_IF_ERROR(field->set(c, key, value));
  }
  PIANOLA_RETURN_IF_ERROR(c.validate());
  return c;
}

Status DroqConfig::validate() const {
  auto d = [](double v) { return format_double(v); };
  auto i = [](int64_t v) { return std::to_string(v); };
  if (hidden < 1 || hidden > 65536) return out_of_range("hidden", i(hidden), "1..65536");
  if (layers < 1 || layers > 64) return out_of_range("layers", i(layers), "1..64");
  if (!(dropout >= 0 && dropout < 1)) return out_of_range("dropout", d(dropout), "0 <= p < 1");
  if (num_critics < 1 || num_critics > 64) return out_of_range("num_critics", i(num_critics), "1..64");
  if (!(lr > 0 && std::isfinite(lr))) return out_of_range("lr", d(lr), "> 0");
  if (!(adam_beta1 >= 0 && adam_beta1 < 1)) return out_of_range("adam_beta1", d(adam_beta1), "0 <= beta1 < 1");
  if (!(adam_beta2 >= 0 && adam_beta2 < 1)) return out_of_range("adam_beta2", d(adam_beta2), "0 <= beta2 < 1");
  if (!(adam_eps > 0 && std::isfinite(adam_eps))) return out_of_range("adam_eps", d(adam_eps), "> 0");
  if (!(weight_decay >= 0 && std::isfinite(weight_decay))) return out_of_range("weight_decay", d(weight_decay), ">= 0");
  if (batch_size < 1) return out_of_range("batch_size", i(batch_size), ">= 1");
  if (!(discount >= 0 && discount <= 1)) return out_of_range("discount", d(discount), "0 <= discount <= 1");
  if (!(tau > 0 && tau <= 1)) return out_of_range("tau", d(tau), "0 < tau <= 1");
  if (!(init_temperature > 0 && std::isfinite(init_temperature)))
    return out_of_range("init_temperature", d(init_temperature), "> 0");
  if (!std::isfinite(target_entropy_per_action))
    return out_of_range("target_entropy_per_action", d(target_entropy_per_action), "a finite number");
  if (!std::isfinite(log_std_min)) return out_of_range("log_std_min", d(log_std_min), "a finite number");
  if (!(std::isfinite(log_std_max) && log_std_max > log_std_min))
    return out_of_range("log_std_max", d(log_std_max), "finite and > log_std_min");
  if (warmup_steps < 0) return out_of_range("warmup_steps", i(warmup_steps), ">= 0");
  if (replay_capacity < 1) return out_of_range("replay_capacity", i(replay_capacity), ">= 1");
  if (!(updates_per_step > 0 && std::isfinite(updates_per_step)))
    return out_of_range("updates_per_step", d(updates_per_step), "> 0");
  if (threads < 1 || threads > 1024) return out_of_range("threads", i(threads), "1..1024");
  return {};
}

}  // namespace pianola::learner
