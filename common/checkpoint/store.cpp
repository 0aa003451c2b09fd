#include "common/checkpoint/store.h"

#include <set>

#include "common/checkpoint/archive.h"
#include "common/log.h"
#include "common/text.h"

namespace pianola {

namespace fs = std::filesystem;

void CheckpointStore::scan() {
  std::set<std::string> present;
  for (const auto& [path, job] : candidates()) {
    present.insert(path);
    std::error_code ec;
    const auto mtime = fs::last_write_time(path, ec);
    const auto size = ec ? 0 : fs::file_size(path, ec);
    if (ec) continue;  // vanished between listing and stat: the next scan sees
    auto it = files_.find(path);
    if (it != files_.end() && it->second.mtime == mtime && it->second.size == size) continue;
    FileState fresh{mtime, size, std::nullopt};
    if (it != files_.end() && it->second.served) withdraw(*it->second.served, path + " changed");
    fresh.served = load(path, job);
    files_[path] = fresh;
  }
  for (auto it = files_.begin(); it != files_.end();) {
    if (present.count(it->first)) {
      ++it;
      continue;
    }
    if (it->second.served) withdraw(*it->second.served, it->first + " was removed");
    it = files_.erase(it);
  }
}

std::map<std::string, std::string> CheckpointStore::candidates() {
  std::map<std::string, std::string> out;
  std::error_code ec;
  fs::directory_iterator top(dir_, ec), end;
  if (ec) {
    if (!dir_error_logged_)
      log_line(LogLevel::kError, "ckpt serve", "cannot read " + dir_.string() + ": " + ec.message());
    dir_error_logged_ = true;
    return out;
  }
  dir_error_logged_ = false;
  auto wanted = [](const fs::path& p) {
    const std::string name = p.filename().string();
    return !name.empty() && name[0] != '.' && p.extension() == ".pnl";
  };
  for (; top != end; top.increment(ec)) {
    if (ec) break;
    const fs::path& p = top->path();
    if (p.filename().string().rfind('.', 0) == 0) continue;
    std::error_code e2;
    if (top->is_regular_file(e2) && wanted(p)) {
      out[p.string()] = "";
    } else if (top->is_directory(e2)) {
      fs::directory_iterator sub(p, e2);
      for (; !e2 && sub != end; sub.increment(e2)) {
        std::error_code e3;
        if (sub->is_regular_file(e3) && wanted(sub->path())) out[sub->path().string()] = p.filename().string();
      }
    }
  }
  return out;
}

std::nullopt_t CheckpointStore::skip(const std::string& path, const std::string& why) {
  // Archive and file errors already start with the path.
  const std::string text = why.rfind(path + ": ", 0) == 0 ? why.substr(path.size() + 2) : why;
  log_line(LogLevel::kWarn, "ckpt serve", "skipping " + path + ": " + text);
  return std::nullopt;
}

void CheckpointStore::withdraw(const Key& key, const std::string& why) {
  (void)publisher_.withdraw(key.first, key.second);
  owner_.erase(key);
  log_line(LogLevel::kInfo, "ckpt serve", "withdrew '" + key.first + "' v" + std::to_string(key.second) + ": " + why);
}

std::optional<CheckpointStore::Key> CheckpointStore::load(const std::string& path, const std::string& dir_job) {
  auto bytes = read_file(path);
  if (!bytes.ok()) return skip(path, bytes.status().message());
  auto archive = decode_archive(*bytes, path);
  if (!archive.ok()) return skip(path, archive.status().message());
  const auto& md = archive->metadata;
  auto meta = [&](const std::string& key) -> std::optional<std::string> {
    auto it = md.find(key);
    return it == md.end() ? std::nullopt : std::optional<std::string>(it->second);
  };
  Key key;
  if (!dir_job.empty()) {
    const auto v = checkpoint_file_version(fs::path(path).filename().string());
    if (!v) return skip(path, "the name is not v<version>.pnl (layout: DIR/<job>/v<version>.pnl)");
    key = {dir_job, *v};
    if (auto j = meta("job_id"); j && *j != dir_job)
      return skip(path, "its metadata says job_id '" + *j + "', its directory says '" + dir_job + "'");
    if (auto mv = meta("version"); mv && *mv != std::to_string(*v))
      return skip(path, "its metadata says version " + *mv + ", its name says " + std::to_string(*v));
  } else {
    auto j = meta("job_id");
    auto mv = meta("version");
    if (!j || j->empty() || !mv)
      return skip(path,
                  "a checkpoint directly in DIR needs job_id and version in its metadata "
                  "(or put it at DIR/<job>/v<version>.pnl)");
    auto v = parse_u64(*mv, "metadata version");
    if (!v.ok()) return skip(path, v.status().message());
    key = {*j, *v};
  }
  uint64_t steps[2] = {0, 0};
  const char* names[2] = {"learner_steps", "env_steps"};
  for (int i = 0; i < 2; ++i) {
    if (auto s = meta(names[i])) {
      auto n = parse_u64(*s, std::string("metadata ") + names[i]);
      if (!n.ok()) return skip(path, n.status().message());
      steps[i] = *n;
    }
  }
  if (auto it = owner_.find(key); it != owner_.end() && it->second != path)
    return skip(path, "'" + key.first + "' v" + std::to_string(key.second) + " is already served from " + it->second);
  if (Status st = publisher_.publish(key.first, key.second, steps[0], steps[1], *bytes); !st.ok()) {
    log_line(LogLevel::kError, "ckpt serve", "could not publish " + path + ": " + st.message());
    return std::nullopt;
  }
  owner_[key] = path;
  log_line(LogLevel::kInfo, "ckpt serve",
           "serving '" + key.first + "' v" + std::to_string(key.second) + " (" + human_bytes(bytes->size()) +
               ") from " + path);
  return key;
}

}  // namespace pianola
