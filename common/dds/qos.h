// The named QoS profiles of pianola, in one place (STYLE.md, point 9).
//
// Each topic carries one kind of data and gets the profile named for it. Both DDS backends map a
// QosSpec onto their vendor's QoS; transport and discovery settings live in deploy/ config files.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace pianola {

enum class QosProfile {
  kTransitions,  // reliable, keep-all with bounded resources: back-pressure, never drops
  kWeights,      // reliable, transient-local, latest per key: a late joiner gets the newest
  kCheckpoints,  // reliable, transient-local, one sample per (job, version, chunk)
  kTelemetry,    // best effort, shallow: old figures are worthless
  kControl,      // reliable, keep-all bounded: requests and replies must arrive
};

struct QosSpec {
  bool reliable = true;
  bool transient_local = false;
  bool keep_all = false;
  int32_t depth = 1;                      // keep-last depth (per instance)
  int32_t max_samples = -1;               // -1: unlimited
  int32_t max_instances = -1;             // -1: unlimited
  int32_t max_samples_per_instance = -1;  // -1: unlimited
  // > 0: a writer's own history holds at most this many samples (readers keep max_samples). For a
  // keep-all writer it is the window of unacknowledged samples: kept below the readers' socket
  // buffers, a burst waits for acknowledgements instead of overflowing a socket and being repaired.
  int32_t writer_max_samples = -1;
  double max_blocking_s = 0.1;       // how long a reliable write may block on a full history
  double heartbeat_period_s = 0.05;  // reliable writers (Fast DDS; Cyclone adapts by itself)
};

QosSpec qos_spec(QosProfile profile);
// What a writer of `spec` uses: its history bounded by writer_max_samples, where that is set.
QosSpec writer_qos(const QosSpec& spec);
// What a monitoring reader (`pianola topic echo|hz`, `pianola monitor`) asks for: the profile, but
// best effort where the profile is keep-all, so a slow monitor never back-pressures the writers.
QosSpec monitoring_qos(QosProfile profile);
// Why `spec` is inconsistent (e.g. max_samples < max_instances * max_samples_per_instance), if it is.
// Both vendors would refuse such QoS; the bus checks it first so the error names the fields.
std::optional<std::string> qos_problem(const QosSpec& spec);
std::string_view profile_name(QosProfile profile);
std::optional<QosProfile> profile_from_name(std::string_view name);

}  // namespace pianola
