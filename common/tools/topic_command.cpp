// `pianola topic list | echo TOPIC | hz TOPIC`: look at any pianola process's topics, like `ros2 topic`.
#include <algorithm>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/dispatch.h"
#include "common/dds/topics.h"
#include "common/json.h"
#include "common/shutdown.h"
#include "common/tools/commands.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola topic list [--wait S] [--json] [--known]\n"
    "       pianola topic echo TOPIC [--count N] [--json] [--full] [--timeout S]\n"
    "       pianola topic hz TOPIC [--count N] [--window S] [--json] [--timeout S]\n"
    "\n"
    "list   topics seen on the DDS domain, with writer and reader counts (--known: pianola's own\n"
    "       topics, types and QoS profiles, without DDS)\n"
    "echo   print samples of a pianola topic as they arrive (--json: one JSON object per line;\n"
    "       --full: do not shorten long arrays)\n"
    "hz     print the rate of a topic once a second\n";

const std::vector<FlagSpec> kFlags = {
    {"wait", true, "seconds to listen to discovery before listing (default 2)"},
    {"json", false, "machine-readable output"},
    {"known", false, "list pianola's registered topics instead of discovering"},
    {"count", true, "exit after N samples (echo) or N reports (hz)"},
    {"full", false, "echo: print arrays in full"},
    {"timeout", true, "exit with status 1 if nothing arrives within S seconds (default: wait forever)"},
    {"window", true, "hz: averaging window in seconds (default 5)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("topic", st); }

Result<std::unique_ptr<Bus>> open_tool_bus(const Args& args) {
  BusOptions bo = args.bus_options();
  bo.participant_name = "pianola-topic";
  return Bus::open(bo);
}

// Subscribes to any pianola topic with a monitoring QoS; `on_sample` gets the decoded message.
Result<Subscription> subscribe_any(Bus& bus, const TopicSpec& spec,
                                   std::function<void(TypeId, const void*)> on_sample) {
  return dispatch_type(spec.type, [&]<class T>() {
    SubscribeOptions<T> so;
    so.qos = monitoring_qos(spec.profile);
    return bus.subscribe<T>(
        spec.name, [on_sample](const T& sample) { on_sample(TypeTraits<T>::kId, &sample); }, so);
  });
}

int list_known(bool json) {
  if (json) {
    std::printf("[");
    bool first = true;
    for (const auto& t : all_topics()) {
      std::printf("%s{\"topic\":%s,\"type\":%s,\"qos\":%s,\"doc\":%s}", first ? "" : ",",
                  json_quote(std::string(t.name)).c_str(), json_quote(wire_type_name(t.type)).c_str(),
                  json_quote(std::string(profile_name(t.profile))).c_str(), json_quote(std::string(t.doc)).c_str());
      first = false;
    }
    std::printf("]\n");
    return 0;
  }
  std::printf("%-30s %-20s %-12s %s\n", "TOPIC", "TYPE", "QOS", "WHAT");
  for (const auto& t : all_topics())
    std::printf("%-30s %-20s %-12s %s\n", std::string(t.name).c_str(), type_name(t.type),
                std::string(profile_name(t.profile)).c_str(), std::string(t.doc).c_str());
  return 0;
}

int list_discovered(const Args& args) {
  auto wait = args.get_double("wait", 2.0);
  if (!wait.ok()) return fail(wait.status());
  const BusOptions& bo = args.bus_options();
  auto bus = open_tool_bus(args);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal stop;
  (*bus)->discovered_endpoints();  // starts listening to discovery
  stop.wait_for(std::chrono::milliseconds(static_cast<long long>(*wait * 1000)));

  struct Row {
    std::string type;
    std::set<std::string> writers, readers, participants;
  };
  std::map<std::string, Row> rows;
  const std::string self = (*bus)->participant_guid();
  for (const auto& ep : (*bus)->discovered_endpoints()) {
    Row& r = rows[ep.topic];
    r.type = ep.type;
    (ep.is_writer ? r.writers : r.readers).insert(ep.guid);
    r.participants.insert(ep.participant);
  }
  if (args.has("json")) {
    std::printf("[");
    bool first = true;
    for (const auto& [topic, r] : rows) {
      const TopicSpec* spec = find_topic(topic);
      std::printf("%s{\"topic\":%s,\"type\":%s,\"writers\":%zu,\"readers\":%zu,\"participants\":%zu,\"pianola\":%s}",
                  first ? "" : ",", json_quote(topic).c_str(), json_quote(r.type).c_str(), r.writers.size(),
                  r.readers.size(), r.participants.size(), spec ? "true" : "false");
      first = false;
    }
    std::printf("]\n");
    return 0;
  }
  if (rows.empty()) {
    std::printf("no topics seen on domain %u (%s) within %.1f s\n", bo.domain,
                std::string(vendor_name(bo.vendor)).c_str(), *wait);
    return 0;
  }
  std::printf("%-30s %-34s %8s %8s\n", "TOPIC", "TYPE", "WRITERS", "READERS");
  for (const auto& [topic, r] : rows)
    std::printf("%-30s %-34s %8zu %8zu\n", topic.c_str(), r.type.c_str(), r.writers.size(), r.readers.size());
  return 0;
}

int echo(const Args& args, const TopicSpec& spec) {
  auto count = args.get_int("count", 0, 0, 1LL << 40);
  auto timeout = args.get_double("timeout", 0);
  if (!count.ok()) return fail(count.status());
  if (!timeout.ok()) return fail(timeout.status());
  auto bus = open_tool_bus(args);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal stop;
  std::mutex mu;
  uint64_t seen = 0;
  JsonOptions jo;
  jo.max_array = args.has("full") || args.has("json") ? -1 : 8;
  const bool json = args.has("json");
  auto sub = subscribe_any(**bus, spec, [&](TypeId type, const void* sample) {
    std::lock_guard lock(mu);
    if (*count > 0 && seen >= static_cast<uint64_t>(*count)) return;
    const std::string line = to_json(type, sample, jo);
    if (json)
      std::printf("%s\n", line.c_str());
    else
      std::printf("--- %s #%llu\n%s\n", std::string(spec.name).c_str(), static_cast<unsigned long long>(seen + 1),
                  line.c_str());
    std::fflush(stdout);
    if (++seen == static_cast<uint64_t>(*count)) stop.trigger();
  });
  if (!sub.ok()) return fail(sub.status());
  const auto start = std::chrono::steady_clock::now();
  while (!stop.wait_for(std::chrono::milliseconds(100))) {
    std::lock_guard lock(mu);
    if (*timeout > 0 && seen == 0 &&
        std::chrono::steady_clock::now() - start > std::chrono::duration<double>(*timeout)) {
      std::fprintf(stderr, "pianola topic: nothing arrived on %s within %.1f s\n", std::string(spec.name).c_str(),
                   *timeout);
      return 1;
    }
  }
  return 0;
}

int hz(const Args& args, const TopicSpec& spec) {
  auto count = args.get_int("count", 0, 0, 1LL << 40);
  auto window = args.get_double("window", 5.0);
  auto timeout = args.get_double("timeout", 0);
  if (!count.ok()) return fail(count.status());
  if (!window.ok()) return fail(window.status());
  if (!timeout.ok()) return fail(timeout.status());
  auto bus = open_tool_bus(args);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal stop;
  std::mutex mu;
  std::vector<std::chrono::steady_clock::time_point> arrivals;  // within the window
  uint64_t total = 0;
  auto sub = subscribe_any(**bus, spec, [&](TypeId, const void*) {
    std::lock_guard lock(mu);
    arrivals.push_back(std::chrono::steady_clock::now());
    ++total;
  });
  if (!sub.ok()) return fail(sub.status());
  const auto start = std::chrono::steady_clock::now();
  long long reports = 0;
  while (!stop.wait_for(std::chrono::seconds(1))) {
    const auto now = std::chrono::steady_clock::now();
    const auto horizon =
        now - std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(*window));
    std::lock_guard lock(mu);
    arrivals.erase(arrivals.begin(), std::lower_bound(arrivals.begin(), arrivals.end(), horizon));
    if (total == 0) {
      if (*timeout > 0 && now - start > std::chrono::duration<double>(*timeout)) {
        std::fprintf(stderr, "pianola topic: nothing arrived on %s within %.1f s\n", std::string(spec.name).c_str(),
                     *timeout);
        return 1;
      }
      continue;
    }
    const double span = std::min(*window, std::chrono::duration<double>(now - start).count());
    const double rate = arrivals.size() / span;
    if (args.has("json")) {
      std::printf("{\"topic\":%s,\"rate_hz\":%.3f,\"window_s\":%.3f,\"samples\":%zu,\"total\":%llu}\n",
                  json_quote(std::string(spec.name)).c_str(), rate, span, arrivals.size(),
                  static_cast<unsigned long long>(total));
    } else {
      std::printf("%s: %.2f Hz over %.1f s (%zu samples, %llu total)\n", std::string(spec.name).c_str(), rate, span,
                  arrivals.size(), static_cast<unsigned long long>(total));
    }
    std::fflush(stdout);
    if (*count > 0 && ++reports >= *count) break;
  }
  return 0;
}

int run_topic(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 2, kFlags, true);
  if (!args.ok()) {
    std::fprintf(stderr, "pianola topic: %s\n%s", args.status().message().c_str(), kUsage);
    return 2;
  }
  const auto& pos = args->positionals();
  if (args->has("help") || pos.empty()) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str());
    return pos.empty() && !args->has("help") ? 2 : 0;
  }
  const std::string& verb = pos[0];
  if (verb == "list") return args->has("known") ? list_known(args->has("json")) : list_discovered(*args);
  if (verb == "echo" || verb == "hz") {
    if (pos.size() != 2) {
      std::fprintf(stderr, "pianola topic %s: give one TOPIC\n%s", verb.c_str(), kUsage);
      return 2;
    }
    const TopicSpec* spec = find_topic(pos[1]);
    if (spec == nullptr) {
      std::fprintf(stderr, "pianola topic: '%s' is not a pianola topic; `pianola topic list --known` lists them\n",
                   pos[1].c_str());
      return 2;
    }
    return verb == "echo" ? echo(*args, *spec) : hz(*args, *spec);
  }
  std::fprintf(stderr, "pianola topic: unknown verb '%s'\n%s", verb.c_str(), kUsage);
  return 2;
}

}  // namespace

Command topic_command() { return {"topic", "list topics, echo samples, measure rates", &run_topic}; }

}  // namespace pianola
