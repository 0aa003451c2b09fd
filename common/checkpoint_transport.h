// Checkpoints over DDS: a checkpoint file travels as one CheckpointManifest plus hashed
// CheckpointChunks on transient-local topics (QoS profile "checkpoints"), so any process can pull
// the latest checkpoint of a job, or a given version, with no shared filesystem — also after the
// learner that wrote it has exited, when a store (`pianola ckpt serve DIR`) serves the directory.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/bus.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola {

inline constexpr uint32_t kCheckpointChunkBytes = 1 << 20;  // 1 MiB (platform notes: faster than one blob)

// Publishes checkpoints. Keeps the last `keep_versions` versions per job available (older
// instances are unregistered so late joiners do not fetch them). Thread-safe.
class CheckpointPublisher {
 public:
  static Result<std::unique_ptr<CheckpointPublisher>> create(Bus& bus, std::string origin, int keep_versions = 2);
  ~CheckpointPublisher();

  // `bytes` is a whole checkpoint file (an encoded Archive). Returns once written to DDS.
  Status publish(const std::string& job_id, uint64_t version, uint64_t learner_steps, uint64_t env_steps,
                 std::span<const uint8_t> bytes);

 private:
  struct Impl;
  explicit CheckpointPublisher(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Manifests visible on the domain within `wait` (newest per (job, version)), sorted by job then version.
Result<std::vector<CheckpointManifest>> list_checkpoints(Bus& bus, std::chrono::milliseconds wait);

// Fetches the checkpoint of `job_id` (the newest version seen within `timeout`, or exactly
// `version`), verifies every chunk hash and the whole-file hash, and returns the file bytes.
// Errors: not_found (no such job/version on the domain: say which versions exist), timeout
// (chunks missing: say how many), corrupt (a hash mismatch: name the chunk).
Result<std::vector<uint8_t>> pull_checkpoint(Bus& bus, const std::string& job_id, std::optional<uint64_t> version,
                                             std::chrono::milliseconds timeout);

}  // namespace pianola
