// CheckpointStore: publishes every valid checkpoint file of one directory over DDS (through a
// CheckpointPublisher), so checkpoints stay pullable after their learner exits (`pianola ckpt serve`).
//
// Directory layout (both are accepted at once):
//   DIR/<job>/v<version>.pnl   job and version from the path; the archive's "job_id" and "version"
//                              metadata, when present, must agree with it
//   DIR/<name>.pnl             job and version from the archive's "job_id" and "version" metadata
// learner_steps and env_steps come from the metadata keys of the same names (0 when absent). Hidden
// files (write_file_atomic's temporaries) and anything else are ignored. A file that is not a valid
// archive is skipped with one log line until it changes; a removed file's version is withdrawn.
//
// Thread safety: one thread calls scan(); the publisher must outlive the store.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>

#include "common/checkpoint/transport.h"

namespace pianola {

class CheckpointStore {
 public:
  CheckpointStore(std::filesystem::path dir, CheckpointPublisher& publisher)
      : dir_(std::move(dir)), publisher_(publisher) {}

  // Publishes new and changed files, withdraws removed ones; problems are logged, never fatal.
  void scan();
  // How many checkpoint versions are served now.
  size_t served() const { return owner_.size(); }

 private:
  using Key = std::pair<std::string, uint64_t>;  // job, version
  struct FileState {
    std::filesystem::file_time_type mtime{};
    uintmax_t size = 0;
    std::optional<Key> served;  // what this file is published as
  };

  // path -> job from the directory name ("" for files directly in DIR).
  std::map<std::string, std::string> candidates();
  // Logs why `path` is not served; returns nullopt for load()'s convenience.
  std::nullopt_t skip(const std::string& path, const std::string& why);
  void withdraw(const Key& key, const std::string& why);
  // Reads, checks and publishes one file; returns what it is published as, or nullopt (logged).
  std::optional<Key> load(const std::string& path, const std::string& dir_job);

  std::filesystem::path dir_;
  CheckpointPublisher& publisher_;
  std::map<std::string, FileState> files_;
  std::map<Key, std::string> owner_;  // served version -> its file
  bool dir_error_logged_ = false;
};

}  // namespace pianola
