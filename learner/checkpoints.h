// A learner job's checkpoint files, <dir>/<job_id>/v<version>.pnl (common/checkpoint/transport.h
// names them): finding the newest valid one, reading the resume point from it, and storing a new
// one while keeping only the newest few. Every algorithm's checkpoints go through here; what is in
// an archive is the service's and the algorithm's business (learner/service.cpp, algorithm.h).
// Thread-safe (no shared state); one writer per job directory.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/status.h"

namespace pianola::learner {

// The job's checkpoint files, newest version first (files not named v<version>.pnl are ignored).
std::vector<std::filesystem::path> checkpoint_files(const std::string& dir, const std::string& job_id);

// A checkpoint to resume from: its archive and the service's counters in it.
struct ResumePoint {
  std::string path;
  Archive archive;
  uint64_t env_steps = 0;  // metadata "env_steps"
  uint64_t version = 0;    // metadata "version": the weights version it was written at
};

// The newest valid checkpoint of the job (latest_checkpoint, learner/service.h) read and decoded;
// std::nullopt when there is none. Errors: the file cannot be read again, or its env_steps or
// version metadata is missing or not a count (corrupt).
Result<std::optional<ResumePoint>> read_resume_point(const std::string& dir, const std::string& job_id);

// <dir>/<job_id>/replay.bin: the job's replay buffer (ReplayBuffer::save), one file, saved after each
// checkpoint and so from the newest one or (a learner killed between the two) the one before.
std::string replay_file_path(const std::string& dir, const std::string& job_id);

// Writes `bytes` as checkpoint `version` of the job atomically (creating the job's directory),
// then removes all but the newest max(1, keep) files. Returns the path written.
Result<std::string> store_checkpoint(const std::string& dir, const std::string& job_id, uint64_t version,
                                     std::span<const uint8_t> bytes, int keep);

}  // namespace pianola::learner
