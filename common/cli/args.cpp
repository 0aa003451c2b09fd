#include "common/cli/args.h"

#include <charconv>
#include <cstdlib>

namespace pianola {

Result<Args> Args::parse(int argc, char** argv, int first, const std::vector<FlagSpec>& flags, bool dds) {
  Args a;
  if (dds) {
    auto env = bus_options_from_env();
    if (!env.ok()) return env.status();
    a.bus_ = *env;
  }
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0 || arg == "--") {
      a.positionals_.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2);
    std::optional<std::string> value;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const bool is_dds = dds && (name == "dds" || name == "domain" || name == "dds-config");
    const FlagSpec* spec = nullptr;
    for (const auto& f : flags)
      if (f.name == name) spec = &f;
    if (spec == nullptr && !is_dds) return invalid_argument("unknown flag --" + name + " (see --help)");
    const bool takes_value = is_dds || spec->takes_value;
    if (takes_value && !value) {
      if (i + 1 >= argc) return invalid_argument("flag --" + name + " needs a value");
      value = argv[++i];
    }
    if (!takes_value && value) return invalid_argument("flag --" + name + " takes no value");
    if (is_dds) {
      auto applied = apply_bus_flag(a.bus_, "--" + name, *value);
      if (!applied.ok()) return applied.status();
      continue;
    }
    // A repeated --set adds its settings to the earlier ones (a later value of a key wins, as within
    // one --set); any other flag given twice is an error, not a silent override.
    if (auto it = a.values_.find(name); it != a.values_.end()) {
      if (name != "set") return invalid_argument("flag --" + name + " is given twice; give it once");
      it->second += "," + value.value_or("");
      continue;
    }
    a.values_[name] = value.value_or("");
  }
  return a;
}

std::optional<std::string> Args::get(std::string_view name) const {
  auto it = values_.find(std::string(name));
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::string Args::get_or(std::string_view name, std::string fallback) const {
  auto v = get(name);
  return v ? *v : fallback;
}

Result<long long> Args::get_int(std::string_view name, long long fallback, long long min, long long max) const {
  auto v = get(name);
  if (!v) return fallback;
  long long out = 0;
  auto [ptr, ec] = std::from_chars(v->data(), v->data() + v->size(), out);
  if (ec != std::errc() || ptr != v->data() + v->size() || out < min || out > max)
    return invalid_argument("--" + std::string(name) + " '" + *v + "' must be a whole number in [" +
                            std::to_string(min) + ", " + std::to_string(max) + "]");
  return out;
}

Result<double> Args::get_double(std::string_view name, double fallback) const {
  auto v = get(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double out = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || *end != '\0')
    return invalid_argument("--" + std::string(name) + " '" + *v + "' is not a number");
  return out;
}

std::string flag_help(const std::vector<FlagSpec>& flags, bool dds) {
  std::string out;
  auto line = [&](const std::string& left, const std::string& help) {
    std::string l = "  " + left;
    if (l.size() < 26)
      l.resize(26, ' ');
    else
      l += "  ";
    out += l + help + "\n";
  };
  for (const auto& f : flags) line("--" + f.name + (f.takes_value ? " VALUE" : ""), f.help);
  if (dds) {
    line("--dds cyclone|fastdds", "DDS vendor (env PIANOLA_DDS; default cyclone)");
    line("--domain N", "DDS domain 0..232 (env PIANOLA_DOMAIN; default 0)");
    line("--dds-config FILE", "vendor config file (env PIANOLA_DDS_CONFIG; default: loopback only)");
  }
  return out;
}

}  // namespace pianola
