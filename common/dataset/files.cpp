// list_shards, load_shards and merge_shards (common/dataset/dataset.h): shards as files of a dataset.
#include <algorithm>
#include <filesystem>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

#include "common/dataset/dataset.h"

namespace pianola::dataset {
namespace {

namespace fs = std::filesystem;

bool hidden(const fs::path& p) {
  const std::string name = p.filename().string();
  return !name.empty() && name[0] == '.';
}

// The key of a trajectory within a dataset: its clip and its id.
std::string dataset_key(const ShardInfo& info, const std::string& id) {
  return info.clip.song_id + "\n" + std::to_string(info.clip.index) + "\n" + id;
}

// The first field in which two shards' infos differ ("" when they agree on everything merging
// needs: all but pianola_version and schema_version).
std::string first_difference(const ShardInfo& a, const ShardInfo& b) {
  if (!(a.clip == b.clip)) return "clip";
  if (!(a.song == b.song)) return "song";
  if (a.control_dt != b.control_dt) return "control_dt";
  if (a.job_id != b.job_id) return "job_id";
  if (a.hand != b.hand) return "hand";
  if (a.state_dim != b.state_dim || a.action_dim != b.action_dim) return "state_dim/action_dim";
  if (a.expert_job_id != b.expert_job_id || a.expert_sha256 != b.expert_sha256 ||
      a.expert_version != b.expert_version || a.expert_f1 != b.expert_f1)
    return "expert";
  if (a.config != b.config) return "config";
  return "";
}

}  // namespace

Result<std::vector<std::string>> list_shards(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return not_found("listing shards at " + path + ": no such file or directory");
  if (!fs::is_directory(st)) return std::vector<std::string>{path};
  std::vector<std::string> out;
  fs::recursive_directory_iterator it(path, fs::directory_options::skip_permission_denied, ec);
  for (const fs::recursive_directory_iterator end; !ec && it != end; it.increment(ec)) {
    if (hidden(it->path())) {
      if (it->is_directory(ec)) it.disable_recursion_pending();
      continue;
    }
    if (it->path().extension() == ".h5" && it->is_regular_file(ec)) out.push_back(it->path().string());
  }
  if (ec) return internal_error("listing shards under " + path + ": " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

Result<std::vector<std::string>> list_shards(const std::vector<std::string>& paths) {
  std::vector<std::string> files;
  for (const std::string& p : paths) {
    auto listed = list_shards(p);
    if (!listed.ok()) return listed.status();
    if (listed->empty()) return not_found("no shards (*.h5 files) under " + p);
    files.insert(files.end(), listed->begin(), listed->end());
  }
  return files;
}

Result<std::vector<Shard>> load_shards(const std::vector<std::string>& paths, uint64_t* duplicates) {
  auto files = list_shards(paths);
  if (!files.ok()) return files.status();
  std::vector<Shard> shards;
  std::unordered_set<std::string> seen;
  uint64_t dropped = 0;
  for (const std::string& file : *files) {
    auto shard = read_shard(file);
    if (!shard.ok()) return shard.status();
    std::vector<Trajectory> kept;
    for (Trajectory& t : shard->trajectories) {
      if (seen.insert(dataset_key(shard->info, t.id)).second) {
        kept.push_back(std::move(t));
      } else {
        ++dropped;
      }
    }
    shard->trajectories = std::move(kept);
    if (!shard->trajectories.empty()) shards.push_back(std::move(*shard));
  }
  if (duplicates) *duplicates = dropped;
  return shards;
}

Status merge_shards(const std::vector<std::string>& inputs, const std::string& output) {
  const std::string context = "merging into " + output;
  if (inputs.empty()) return invalid_argument(context + ": no input shards");
  ShardInfo info;
  std::vector<Trajectory> merged;
  std::unordered_map<std::string, std::pair<size_t, std::string>> where;  // id -> (index in merged, file)
  for (size_t k = 0; k < inputs.size(); ++k) {
    auto shard = read_shard(inputs[k]);
    if (!shard.ok()) return shard.status().with_context(context);
    if (k == 0) info = shard->info;
    if (const std::string field = first_difference(info, shard->info); !field.empty())
      return invalid_argument(context + ": " + inputs[k] + " differs from " + inputs[0] + " in its " + field +
                              "; only shards of one clip and job merge");
    for (Trajectory& t : shard->trajectories) {
      const auto it = where.find(t.id);
      if (it == where.end()) {
        where.emplace(t.id, std::make_pair(merged.size(), inputs[k]));
        merged.push_back(std::move(t));
      } else if (!(merged[it->second.first] == t)) {
        return invalid_argument(context + ": trajectory '" + t.id + "' is in " + it->second.second + " and in " +
                                inputs[k] + " with different contents; keep one of them");
      }
    }
  }
  return write_shard(output, info, merged);
}

}  // namespace pianola::dataset
