// Checkpoints over DDS: a checkpoint file travels as one CheckpointManifest plus hashed
// CheckpointChunks on transient-local topics (QoS profile "checkpoints"), so any process can pull
// the latest checkpoint of a job, or a given version, with no shared filesystem — also after the
// learner that wrote it has exited, when a store (`pianola ckpt serve DIR`) serves the directory.
//
// Wire protocol. A file of N bytes is cut into ceil(N / chunk_bytes) chunks, each its own instance
// (job_id, version, index) on topics::kCheckpointChunks; then one manifest, instance (job_id,
// version) on topics::kCheckpointManifests, carries the sizes and the SHA-256 of the whole file and
// of every chunk. Chunks are written before the manifest, so a reader that sees a manifest can
// expect its chunks. Each published version has its own pair of DataWriters: withdrawing a version
// deletes them, which unregisters its instances everywhere and drops them from the transient-local
// history, so late joiners never fetch it (the bus has no unregister/dispose call).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/dds/bus.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola {

inline constexpr uint32_t kCheckpointChunkBytes = 1 << 20;  // 1 MiB (platform notes: faster than one blob)

// The on-disk layout learners write and `pianola ckpt serve` reads: DIR/<job>/v<version>.pnl.
std::string checkpoint_file_path(const std::string& dir, const std::string& job_id, uint64_t version);
// The version in a file name "v<version>.pnl" (decimal digits only), or std::nullopt.
std::optional<uint64_t> checkpoint_file_version(const std::string& file_name);

// Publishes checkpoints. Keeps the last `keep_versions` versions per job available (older
// instances are unregistered so late joiners do not fetch them); `keep_versions` <= 0 keeps every
// version (a store). "Last" means highest version number, not most recently published.
//
// Every kept version stays in memory (the writers' transient-local history) until it is withdrawn
// or the publisher is destroyed. Destroy the publisher before the Bus. Thread-safe; publish() calls
// are serialized.
class CheckpointPublisher {
 public:
  static Result<std::unique_ptr<CheckpointPublisher>> create(Bus& bus, std::string origin, int keep_versions = 2);
  ~CheckpointPublisher();

  // `bytes` is a whole checkpoint file (an encoded Archive; not checked here). Returns once written
  // to DDS. Publishing a (job, version) that is already published replaces it. Errors: invalid
  // argument (empty job id or file), or a DDS write failure.
  Status publish(const std::string& job_id, uint64_t version, uint64_t learner_steps, uint64_t env_steps,
                 std::span<const uint8_t> bytes);

  // Stops serving one version (its instances are unregistered). not_found when it is not published.
  Status withdraw(const std::string& job_id, uint64_t version);

  // (job, version) pairs currently served, sorted.
  std::vector<std::pair<std::string, uint64_t>> published() const;

 private:
  struct Impl;
  explicit CheckpointPublisher(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The manifest and chunks that describe `bytes` (what publish() writes). For tests and tools that
// write the topics by hand; `chunk_bytes` must be > 0.
struct CheckpointMessages {
  CheckpointManifest manifest;
  std::vector<CheckpointChunk> chunks;
};
CheckpointMessages make_checkpoint_messages(const std::string& job_id, uint64_t version, uint64_t learner_steps,
                                            uint64_t env_steps, std::span<const uint8_t> bytes,
                                            const std::string& origin, uint32_t chunk_bytes = kCheckpointChunkBytes);

// Manifests visible on the domain within `wait` (newest per (job, version)), sorted by job then version.
Result<std::vector<CheckpointManifest>> list_checkpoints(Bus& bus, std::chrono::milliseconds wait);

// Fetches the checkpoint of `job_id` (the newest version seen within `timeout`, or exactly
// `version`), verifies every chunk hash and the whole-file hash, and returns the file bytes.
// Errors: not_found (no such job/version on the domain: say which versions exist), timeout
// (chunks missing: say how many), corrupt (a hash mismatch: name the chunk).
//
// Without `version`, the newest is chosen once no new manifest of the job has arrived for
// kCheckpointSettle (transient-local history from several writers arrives over a few ms). With
// `version`, it proceeds as soon as that manifest arrives. `timeout` bounds the whole call. When
// `manifest` is given it receives the manifest of the returned file.
inline constexpr std::chrono::milliseconds kCheckpointSettle{500};
Result<std::vector<uint8_t>> pull_checkpoint(Bus& bus, const std::string& job_id, std::optional<uint64_t> version,
                                             std::chrono::milliseconds timeout, CheckpointManifest* manifest = nullptr);

}  // namespace pianola
