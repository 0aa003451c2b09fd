#include "common/dds/bus.h"

#include <charconv>
#include <cstdlib>
#include <thread>

namespace pianola {

const char* type_name(TypeId id) {
  switch (id) {
#define PIANOLA_TYPE_CASE(T) \
  case TypeId::k##T:         \
    return #T;
    PIANOLA_MESSAGE_TYPES(PIANOLA_TYPE_CASE)
#undef PIANOLA_TYPE_CASE
    case TypeId::kCount:
      break;
  }
  return "?";
}

std::string wire_type_name(TypeId id) { return std::string("pianola::wire::") + type_name(id); }

std::string_view vendor_name(Vendor v) { return v == Vendor::kCyclone ? "cyclone" : "fastdds"; }

Result<Vendor> vendor_from_name(std::string_view name) {
  if (name == "cyclone" || name == "cyclonedds") return Vendor::kCyclone;
  if (name == "fastdds" || name == "fast-dds" || name == "fastrtps") return Vendor::kFastDds;
  return invalid_argument("unknown DDS vendor '" + std::string(name) + "': use cyclone or fastdds");
}

namespace {
Result<uint32_t> parse_domain(std::string_view text, std::string_view where) {
  uint32_t v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  // RTPS port mapping allows domains 0..232 with the default port parameters.
  if (ec != std::errc() || ptr != text.data() + text.size() || v > 232)
    return invalid_argument(std::string(where) + " '" + std::string(text) + "' is not a DDS domain (0..232)");
  return v;
}
}  // namespace

Result<BusOptions> bus_options_from_env() {
  BusOptions o;
  if (const char* v = std::getenv("PIANOLA_DDS"); v && *v) {
    auto vendor = vendor_from_name(v);
    if (!vendor.ok()) return vendor.status().with_context("PIANOLA_DDS");
    o.vendor = *vendor;
  }
  if (const char* v = std::getenv("PIANOLA_DOMAIN"); v && *v) {
    auto d = parse_domain(v, "PIANOLA_DOMAIN");
    if (!d.ok()) return d.status();
    o.domain = *d;
  }
  if (const char* v = std::getenv("PIANOLA_DDS_CONFIG"); v && *v) o.config_file = v;
  return o;
}

std::vector<std::string> bus_flags(const BusOptions& opts) {
  std::vector<std::string> f = {"--dds", std::string(vendor_name(opts.vendor)), "--domain",
                                std::to_string(opts.domain)};
  if (!opts.config_file.empty()) f.insert(f.end(), {"--dds-config", opts.config_file});
  return f;
}

Result<bool> apply_bus_flag(BusOptions& opts, std::string_view flag, std::string_view value) {
  if (flag == "--dds") {
    auto vendor = vendor_from_name(value);
    if (!vendor.ok()) return vendor.status().with_context("--dds");
    opts.vendor = *vendor;
    return true;
  }
  if (flag == "--domain") {
    auto d = parse_domain(value, "--domain");
    if (!d.ok()) return d.status();
    opts.domain = *d;
    return true;
  }
  if (flag == "--dds-config") {
    opts.config_file = std::string(value);
    return true;
  }
  return false;
}

Result<std::unique_ptr<Bus>> Bus::open(const BusOptions& options) {
  auto backend = options.vendor == Vendor::kCyclone ? detail::make_cyclone_backend(options)
                                                    : detail::make_fastdds_backend(options);
  if (!backend.ok()) return backend.status();
  return std::unique_ptr<Bus>(new Bus(options, std::move(backend).value()));
}

Bus::~Bus() = default;

Result<QosSpec> Bus::resolve(std::string_view topic, TypeId type, const std::optional<QosSpec>& qos) const {
  return checked(topic, resolve_unchecked(topic, type, qos));
}

Result<QosSpec> Bus::resolve_unchecked(std::string_view topic, TypeId type, const std::optional<QosSpec>& qos) const {
  const TopicSpec* spec = find_topic(topic);
  if (spec == nullptr) {
    if (qos) return *qos;  // private topics (benchmarks, tests) bring their own QoS
    return not_found("'" + std::string(topic) + "' is not a pianola topic (see `pianola topic list --known`)");
  }
  if (spec->type != type)
    return invalid_argument("topic " + std::string(topic) + " carries " + type_name(spec->type) + ", not " +
                            type_name(type));
  return qos ? *qos : qos_spec(spec->profile);
}

Result<QosSpec> Bus::checked(std::string_view topic, Result<QosSpec> spec) {
  if (spec.ok())
    if (auto why = qos_problem(*spec)) return invalid_argument("QoS for " + std::string(topic) + ": " + *why);
  return spec;
}

bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

bool Subscription::wait_for_writers(int n, std::chrono::milliseconds timeout) const {
  return wait_until([&] { return matched_writers() >= n; }, timeout);
}

}  // namespace pianola
