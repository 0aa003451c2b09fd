// How a process joins DDS: vendor, domain and (optionally) a vendor config file.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/status.h"

namespace pianola {

enum class Vendor { kCyclone, kFastDds };

std::string_view vendor_name(Vendor v);  // "cyclone" | "fastdds"
Result<Vendor> vendor_from_name(std::string_view name);

struct BusOptions {
  Vendor vendor = Vendor::kCyclone;
  // DDS domain; fleets (and parallel test runs) on different domains never see each other.
  uint32_t domain = 0;
  // Empty: the embedded loopback-only configuration (nothing leaves the machine). Otherwise a vendor
  // config file: Cyclone DDS XML for cyclone, a Fast DDS XML profiles file for fastdds (see deploy/).
  std::string config_file;
  // Participant name shown by discovery tools, e.g. "learner".
  std::string participant_name = "pianola";
  // Participant indices probed on each peer by unicast discovery: the most pianola processes one
  // host can run on one domain. 120 is the most RTPS's port mapping allows (a participant's ports
  // are 7400 + 250 * domain + 10 + 2 * index (+1); past index 119 they would reach the next domain's).
  int max_participants_per_host = 120;
};

// Defaults from the environment: PIANOLA_DDS (cyclone|fastdds), PIANOLA_DOMAIN (0..232),
// PIANOLA_DDS_CONFIG (file). Flags parsed later override these.
Result<BusOptions> bus_options_from_env();

// Applies one flag (--dds, --domain, --dds-config) to `opts`. Returns true if `flag` was one of them.
Result<bool> apply_bus_flag(BusOptions& opts, std::string_view flag, std::string_view value);

// The flags that put a child process on the same bus: --dds, --domain and, when set, --dds-config.
std::vector<std::string> bus_flags(const BusOptions& opts);

}  // namespace pianola
