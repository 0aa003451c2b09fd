#include "common/dds/qos.h"

#include <algorithm>
#include <array>

namespace pianola {

QosSpec qos_spec(QosProfile profile) {
  QosSpec q;
  switch (profile) {
    case QosProfile::kTransitions:
      // Bounded keep-all: when the learner falls behind, actors block instead of dropping data.
      // Samples are TransitionBatch (32 steps, ~50 KB, by default): 256 of them are 8192 steps and
      // 12.5 MB. A writer keeps at most 64 unacknowledged (3.2 MB, under the 4 MB socket buffers of
      // deploy/'s configs), and heartbeats every 5 ms so that its readers acknowledge a window well
      // before it is full (Fast DDS: a reader acknowledges only when asked).
      q.reliable = true;
      q.keep_all = true;
      q.max_samples = 256;
      q.max_instances = 1;
      q.max_samples_per_instance = 256;
      q.writer_max_samples = 64;
      q.max_blocking_s = 10.0;
      q.heartbeat_period_s = 0.005;
      break;
    case QosProfile::kWeights:
      q.reliable = true;
      q.transient_local = true;
      q.depth = 1;
      q.max_instances = 4096;
      q.max_samples = 4096;
      q.max_samples_per_instance = 1;
      q.max_blocking_s = 5.0;
      break;
    case QosProfile::kCheckpoints:
      q.reliable = true;
      q.transient_local = true;
      q.depth = 1;
      q.max_instances = 1 << 16;
      q.max_samples = 1 << 16;
      q.max_samples_per_instance = 1;
      q.max_blocking_s = 10.0;
      break;
    case QosProfile::kTelemetry:
      q.reliable = false;
      q.depth = 16;
      q.max_samples = 4096;
      break;
    case QosProfile::kControl:
      q.reliable = true;
      q.keep_all = true;
      q.max_samples = 4096;
      q.max_instances = 1;
      q.max_samples_per_instance = 4096;
      q.max_blocking_s = 2.0;
      break;
  }
  return q;
}

QosSpec writer_qos(const QosSpec& spec) {
  QosSpec q = spec;
  if (q.writer_max_samples <= 0) return q;
  q.max_samples = q.max_samples > 0 ? std::min(q.max_samples, q.writer_max_samples) : q.writer_max_samples;
  q.max_samples_per_instance = q.max_samples_per_instance > 0
                                   ? std::min(q.max_samples_per_instance, q.writer_max_samples)
                                   : q.writer_max_samples;
  if (q.max_instances > 0 && static_cast<int64_t>(q.max_instances) * q.max_samples_per_instance > q.max_samples)
    q.max_samples_per_instance = std::max(1, q.max_samples / q.max_instances);
  return q;
}

std::optional<std::string> qos_problem(const QosSpec& q) {
  if (q.max_samples > 0 && q.max_instances > 0 && q.max_samples_per_instance > 0 &&
      static_cast<int64_t>(q.max_samples) < static_cast<int64_t>(q.max_instances) * q.max_samples_per_instance)
    return "max_samples (" + std::to_string(q.max_samples) + ") < max_instances (" + std::to_string(q.max_instances) +
           ") * max_samples_per_instance (" + std::to_string(q.max_samples_per_instance) + ")";
  if (!q.keep_all && q.depth < 1) return std::string("keep-last depth must be >= 1");
  if (!q.keep_all && q.max_samples_per_instance > 0 && q.depth > q.max_samples_per_instance)
    return "depth (" + std::to_string(q.depth) + ") > max_samples_per_instance (" +
           std::to_string(q.max_samples_per_instance) + ")";
  if (q.writer_max_samples > 0 && q.max_samples > 0 && q.writer_max_samples > q.max_samples)
    return "writer_max_samples (" + std::to_string(q.writer_max_samples) + ") > max_samples (" +
           std::to_string(q.max_samples) + ")";
  if (q.max_blocking_s < 0 || q.heartbeat_period_s <= 0) return std::string("negative or zero time");
  return std::nullopt;
}

namespace {
constexpr std::array<std::pair<QosProfile, std::string_view>, 5> kNames = {{
    {QosProfile::kTransitions, "transitions"},
    {QosProfile::kWeights, "weights"},
    {QosProfile::kCheckpoints, "checkpoints"},
    {QosProfile::kTelemetry, "telemetry"},
    {QosProfile::kControl, "control"},
}};
}  // namespace

std::string_view profile_name(QosProfile profile) {
  for (const auto& [p, n] : kNames)
    if (p == profile) return n;
  return "unknown";
}

std::optional<QosProfile> profile_from_name(std::string_view name) {
  for (const auto& [p, n] : kNames)
    if (n == name) return p;
  return std::nullopt;
}

QosSpec monitoring_qos(QosProfile profile) {
  QosSpec q = qos_spec(profile);
  if (q.keep_all && !q.transient_local) {
    q.reliable = false;
    q.keep_all = false;
    q.depth = 256;
  }
  return q;
}

}  // namespace pianola
