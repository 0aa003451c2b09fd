// Command-line parsing shared by every `pianola` subcommand.
//
// A command declares its flags; `parse` then accepts `--name value`, `--name=value` and boolean
// `--name`, collects positionals, and rejects unknown flags with a message naming them. The DDS
// flags (--dds, --domain, --dds-config) are understood by every command that talks DDS.
//
// Why not CLI11 (Debian 12 has 2.1.2, tried 2026-12-16): it accepts what pianola refuses (hex
// integers such as `--steps 0x10`, `--json=false` for a flag), refuses what pianola accepts (an
// empty `--name=`), reports errors by exception, and a TU including it took 10.1 s of CPU to compile
// against 2.2 s for this parser; the parser here is one function with the contract above.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/dds/bus_options.h"
#include "common/status.h"

namespace pianola {

struct FlagSpec {
  std::string name;  // without dashes, e.g. "count"
  bool takes_value = true;
  std::string help;
};

class Args {
 public:
  // Parses argv[first..argc). With `dds` set, also accepts the DDS flags and applies them to the
  // environment's defaults (bus_options()).
  static Result<Args> parse(int argc, char** argv, int first, const std::vector<FlagSpec>& flags, bool dds);

  const std::vector<std::string>& positionals() const { return positionals_; }
  bool has(std::string_view name) const { return values_.count(std::string(name)) > 0; }
  std::optional<std::string> get(std::string_view name) const;
  std::string get_or(std::string_view name, std::string fallback) const;
  Result<long long> get_int(std::string_view name, long long fallback, long long min, long long max) const;
  Result<double> get_double(std::string_view name, double fallback) const;
  const BusOptions& bus_options() const { return bus_; }

 private:
  std::vector<std::string> positionals_;
  std::map<std::string, std::string> values_;
  BusOptions bus_;
};

// "  --name VALUE  help" lines for a usage text.
std::string flag_help(const std::vector<FlagSpec>& flags, bool dds);

}  // namespace pianola
