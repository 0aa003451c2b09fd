#include "learner/checkpoints.h"

#include <algorithm>
#include <cstdlib>

#include "common/checkpoint/transport.h"
#include "common/log.h"
#include "learner/service.h"

namespace pianola::learner {
namespace {

namespace fs = std::filesystem;

// v<version>.pnl -> version, or 0.
uint64_t file_version(const fs::path& p) { return checkpoint_file_version(p.filename().string()).value_or(0); }

Result<uint64_t> metadata_u64(const Archive& a, const std::string& key, const std::string& what) {
  auto v = a.get(key, what);
  if (!v.ok()) return v.status();
  char* end = nullptr;
  const uint64_t x = std::strtoull(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0') return corrupt(what + ": metadata " + key + " = '" + *v + "' is not a count");
  return x;
}

}  // namespace

std::vector<fs::path> checkpoint_files(const std::string& dir, const std::string& job_id) {
  std::vector<fs::path> files;
  std::error_code ec;
  const fs::path d = fs::path(dir) / job_id;
  if (!fs::is_directory(d, ec)) return files;
  for (const auto& e : fs::directory_iterator(d, ec))
    if (e.is_regular_file() && file_version(e.path()) > 0) files.push_back(e.path());
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return file_version(a) > file_version(b); });
  return files;
}

Result<std::string> latest_checkpoint(const std::string& dir, const std::string& job_id) {
  for (const auto& f : checkpoint_files(dir, job_id)) {
    auto bytes = read_file(f.string());
    if (!bytes.ok()) {
      log_line(LogLevel::kWarn, "learner", "skipping checkpoint " + f.string() + ": " + bytes.status().message());
      continue;
    }
    auto a = decode_archive(*bytes, f.string());
    if (!a.ok()) {
      log_line(LogLevel::kWarn, "learner", "skipping checkpoint " + a.status().message());
      continue;
    }
    return f.string();
  }
  return not_found("no valid checkpoint of job '" + job_id + "' in " + dir);
}

Result<std::optional<ResumePoint>> read_resume_point(const std::string& dir, const std::string& job_id) {
  auto path = latest_checkpoint(dir, job_id);
  if (!path.ok()) return std::optional<ResumePoint>();  // not_found is its only error
  auto bytes = read_file(*path);
  if (!bytes.ok()) return bytes.status();
  auto archive = decode_archive(*bytes, *path);
  if (!archive.ok()) return archive.status();
  auto steps = metadata_u64(*archive, "env_steps", *path);
  if (!steps.ok()) return steps.status();
  auto version = metadata_u64(*archive, "version", *path);
  if (!version.ok()) return version.status();
  return std::optional<ResumePoint>(ResumePoint{*path, std::move(archive).value(), *steps, *version});
}

std::string replay_file_path(const std::string& dir, const std::string& job_id) {
  return (fs::path(dir) / job_id / "replay.bin").string();
}

Result<std::string> store_checkpoint(const std::string& dir, const std::string& job_id, uint64_t version,
                                     std::span<const uint8_t> bytes, int keep) {
  const std::string path = checkpoint_file_path(dir, job_id, version);
  const fs::path parent = fs::path(path).parent_path();
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) return unavailable("cannot create checkpoint directory " + parent.string() + ": " + ec.message());
  PIANOLA_RETURN_IF_ERROR(write_file_atomic(path, bytes));
  const auto files = checkpoint_files(dir, job_id);
  for (size_t i = static_cast<size_t>(std::max(1, keep)); i < files.size(); ++i) fs::remove(files[i], ec);
  return path;
}

}  // namespace pianola::learner
