#include "common/dataset/export.h"

#include <cstdio>
#include <unordered_set>

#include "common/dataset/atomic.h"
#include "common/dataset/dataset.h"
#include "common/dataset/h5.h"
#include "common/dataset/sampler.h"
#include "common/json.h"

namespace pianola::dataset {
namespace {

const h5::Filters kExportFilters{kChunkRows, kDeflateLevel};

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string clip_json(const ShardInfo& i) {
  return "{\"song\":{\"song_id\":" + json_quote(i.song.song_id) + ",\"title\":" + json_quote(i.song.title) +
         ",\"source\":" + json_quote(i.song.source) + ",\"stretch\":" + num(i.song.stretch) +
         "},\"clip\":{\"index\":" + std::to_string(i.clip.index) +
         ",\"start_step\":" + std::to_string(i.clip.start_step) + ",\"num_steps\":" + std::to_string(i.clip.num_steps) +
         "},\"job_id\":" + json_quote(i.job_id) + ",\"expert\":{\"job_id\":" + json_quote(i.expert_job_id) +
         ",\"sha256\":" + json_quote(i.expert_sha256) + ",\"version\":" + std::to_string(i.expert_version) +
         ",\"f1\":" + num(i.expert_f1) + "}}";
}

std::string env_args(const ShardInfo& first, const std::vector<std::string>& clips) {
  std::string out =
      "{\"env_name\":\"pianola-rp1m++\",\"type\":\"pianola\",\"env_kwargs\":{\"hand\":" + json_quote(first.hand) +
      ",\"control_dt\":" + num(first.control_dt) + ",\"state_dim\":" + std::to_string(first.state_dim) +
      ",\"action_dim\":" + std::to_string(first.action_dim) +
      ",\"obs_dim\":" + std::to_string(kGoalDim + first.state_dim) + ",\"goal_dim\":" + std::to_string(kGoalDim) +
      "},\"pianola_version\":" + json_quote(build_version()) + ",\"clips\":[";
  for (size_t i = 0; i < clips.size(); ++i) out += (i ? "," : "") + clips[i];
  return out + "]}";
}

// One trajectory's arrays, filled step by step from a StepIterator.
struct Demo {
  std::vector<float> obs, next_obs;
  std::vector<uint8_t> dones;
};

Status write_demo_attrs(hid_t f, const std::string& g, const Shard& shard, const Trajectory& t) {
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, g, "num_samples", static_cast<uint64_t>(t.steps)));
  PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, g, "id", t.id));
  PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, g, "song_id", shard.info.clip.song_id));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, g, "clip_index", shard.info.clip.index));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, g, "seed", t.seed));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, g, "round", t.round));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint8_t>(f, g, "expert_acted", t.expert_acted));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, g, "policy_version", t.policy_version));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint8_t>(f, g, "terminal", t.terminal));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<double>(f, g, "return", t.episode_return));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<float>(f, g, "f1", t.f1));
  return h5::write_string_attr(f, g, "shard", shard.path);
}

Status write_demo(hid_t f, const std::string& g, const Shard& shard, const Trajectory& t, const Demo& d) {
  auto group = h5::create_group(f, g);
  if (!group.ok()) return group.status();
  PIANOLA_RETURN_IF_ERROR(write_demo_attrs(f, g, shard, t));
  const uint64_t n = static_cast<uint64_t>(t.steps), od = kGoalDim + shard.info.state_dim;
  const uint64_t ad = shard.info.action_dim;
  const h5::Filters& fl = kExportFilters;
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, g + "/obs", d.obs.data(), n, od, fl));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, g + "/next_obs", d.next_obs.data(), n, od, fl));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, g + "/actions", t.expert_actions.data(), n, ad, fl));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, g + "/executed_actions", t.actions.data(), n, ad, fl));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, g + "/rewards", t.rewards.data(), n, 0, fl));
  return h5::write_column(f, g + "/dones", d.dones.data(), n, 0, fl);
}

// Writes every trajectory of the shard one[0] as the next demos.
Status write_shard_demos(hid_t f, const std::vector<Shard>& one, ExportReport& report) {
  const Shard& shard = one.front();
  auto it = StepIterator::create(one);
  if (!it.ok()) return it.status();
  Demo d;
  while (it->next()) {
    const Trajectory& t = it->trajectory();
    if (it->step() == 0) d = Demo{};
    d.obs.insert(d.obs.end(), it->obs().begin(), it->obs().end());
    d.next_obs.insert(d.next_obs.end(), it->next_obs().begin(), it->next_obs().end());
    d.dones.push_back(it->step() + 1 == t.steps ? 1 : 0);
    if (it->step() + 1 < t.steps) continue;
    PIANOLA_RETURN_IF_ERROR(write_demo(f, "/data/demo_" + std::to_string(report.demos), shard, t, d));
    ++report.demos;
    report.steps += static_cast<uint64_t>(t.steps);
  }
  return Status::success();
}

// Reads the shards one at a time and writes their demos into the open file `f`.
Status write_all(hid_t f, const std::vector<std::string>& files, ExportReport& report) {
  auto data = h5::create_group(f, "/data");
  if (!data.ok()) return data.status();
  std::unordered_set<std::string> seen;
  std::vector<std::string> clips;
  std::unordered_set<std::string> clip_keys;
  ShardInfo first;
  for (const std::string& file : files) {
    auto shard = read_shard(file);
    if (!shard.ok()) return shard.status();
    const ShardInfo& info = shard->info;
    if (clips.empty()) first = info;
    if (info.state_dim != first.state_dim || info.action_dim != first.action_dim || info.hand != first.hand)
      return invalid_argument(file + " is of hand " + info.hand + " (" + std::to_string(info.state_dim) + "/" +
                              std::to_string(info.action_dim) + "), the first shard of " + first.hand +
                              ": export one hand's shards at a time");
    const std::string clip_key = info.clip.song_id + "\n" + std::to_string(info.clip.index);
    if (clip_keys.insert(clip_key).second) clips.push_back(clip_json(info));
    std::vector<Trajectory> kept;
    for (Trajectory& t : shard->trajectories) {
      if (seen.insert(clip_key + "\n" + t.id).second) {
        kept.push_back(std::move(t));
      } else {
        ++report.duplicates;
      }
    }
    shard->trajectories = std::move(kept);
    std::vector<Shard> one;
    one.push_back(std::move(*shard));
    PIANOLA_RETURN_IF_ERROR(write_shard_demos(f, one, report));
  }
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, "/data", "total", report.steps));
  return h5::write_string_attr(f, "/data", "env_args", env_args(first, clips));
}

}  // namespace

Result<ExportReport> export_robomimic(const std::vector<std::string>& inputs, const std::string& output) {
  h5::silence();
  auto files = list_shards(inputs);
  if (!files.ok()) return files.status();
  ExportReport report;
  const Status st = write_atomically(output, [&](const std::string& tmp) -> Status {
    auto f = h5::create_file(tmp);
    if (!f.ok()) return f.status();
    PIANOLA_RETURN_IF_ERROR(write_all(f->get(), *files, report));
    if (!f->close()) return h5::error(ErrorCode::kInternal, "cannot close (flush) the HDF5 file");
    return Status::success();
  });
  if (!st.ok()) return st.with_context("exporting to " + output);
  return report;
}

}  // namespace pianola::dataset
