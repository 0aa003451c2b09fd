// write_shard (common/dataset/dataset.h): the whole shard into a hidden temporary, fsync, rename,
// fsync of the directory (atomic.h).
#include <span>
#include <unordered_map>

#include "common/dataset/atomic.h"
#include "common/dataset/dataset.h"
#include "common/dataset/h5.h"

namespace pianola::dataset {
namespace {

const h5::Filters kFilters{kChunkRows, kDeflateLevel};

Status write_info(hid_t f, const ShardInfo& info, uint64_t trajectories, uint64_t steps) {
  const std::pair<const char*, std::string> strings[] = {
      {"format", kFormat},
      {"pianola_version", build_version()},
      {"job_id", info.job_id},
      {"hand", info.hand},
      {"expert_job_id", info.expert_job_id},
      {"expert_sha256", info.expert_sha256},
      {"clip_song_id", info.clip.song_id},
  };
  for (const auto& [name, value] : strings) PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, "/", name, value));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "schema_version", kSchemaVersion));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<double>(f, "/", "control_dt", info.control_dt));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "state_dim", info.state_dim));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "action_dim", info.action_dim));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, "/", "expert_version", info.expert_version));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<float>(f, "/", "expert_f1", info.expert_f1));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "clip_index", info.clip.index));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "clip_start_step", info.clip.start_step));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint32_t>(f, "/", "clip_num_steps", info.clip.num_steps));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<uint64_t>(f, "/", "num_trajectories", trajectories));
  return h5::write_attr<uint64_t>(f, "/", "num_steps", steps);
}

Status write_song(hid_t f, const Song& song) {
  auto g = h5::create_group(f, "/song");
  if (!g.ok()) return g.status();
  PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, "/song", "song_id", song.song_id));
  PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, "/song", "title", song.title));
  PIANOLA_RETURN_IF_ERROR(h5::write_string_attr(f, "/song", "source", song.source));
  PIANOLA_RETURN_IF_ERROR(h5::write_attr<double>(f, "/song", "stretch", song.stretch));
  std::vector<uint8_t> pitch, velocity, value;
  std::vector<double> onset, offset, time;
  for (const Note& n : song.notes) {
    pitch.push_back(n.pitch);
    velocity.push_back(n.velocity);
    onset.push_back(n.onset_s);
    offset.push_back(n.offset_s);
  }
  for (const SustainEvent& e : song.sustain) {
    time.push_back(e.time_s);
    value.push_back(e.value);
  }
  const uint64_t k = song.notes.size(), s = song.sustain.size();
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/song/note_pitch", pitch.data(), k, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/song/note_velocity", velocity.data(), k, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/song/note_onset_s", onset.data(), k, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/song/note_offset_s", offset.data(), k, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/song/sustain_time_s", time.data(), s, 0, kFilters));
  return h5::write_column(f, "/song/sustain_value", value.data(), s, 0, kFilters);
}

Status write_config(hid_t f, const ShardInfo& info) {
  std::vector<std::string> cells;
  for (const auto& [key, value] : info.config) {
    cells.push_back(key);
    cells.push_back(value);
  }
  return h5::write_string_column(f, "/config", cells, info.config.size(), 2, kFilters);
}

// One column of /steps: part(t) of every trajectory, concatenated.
template <class Part>
Status write_step_column(hid_t f, const std::string& name, const std::vector<Trajectory>& ts, uint64_t rows,
                         uint64_t cols, Part part) {
  std::vector<float> out;
  out.reserve(rows * std::max<uint64_t>(cols, 1));
  for (const Trajectory& t : ts) {
    const std::span<const float> s = part(t);
    out.insert(out.end(), s.begin(), s.end());
  }
  return h5::write_column(f, name, out.data(), rows, cols, kFilters);
}

Status write_steps(hid_t f, const ShardInfo& info, const std::vector<Trajectory>& ts, uint64_t n) {
  auto g = h5::create_group(f, "/steps");
  if (!g.ok()) return g.status();
  const uint64_t sd = info.state_dim, ad = info.action_dim;
  PIANOLA_RETURN_IF_ERROR(write_step_column(f, "/steps/state", ts, n, sd, [&](const Trajectory& t) {
    return std::span<const float>(t.states.data(), static_cast<size_t>(t.steps) * sd);
  }));
  PIANOLA_RETURN_IF_ERROR(write_step_column(f, "/steps/expert_action", ts, n, ad, [](const Trajectory& t) {
    return std::span<const float>(t.expert_actions);
  }));
  PIANOLA_RETURN_IF_ERROR(write_step_column(f, "/steps/action", ts, n, ad,
                                            [](const Trajectory& t) { return std::span<const float>(t.actions); }));
  PIANOLA_RETURN_IF_ERROR(write_step_column(f, "/steps/reward", ts, n, 0,
                                            [](const Trajectory& t) { return std::span<const float>(t.rewards); }));
  return write_step_column(f, "/steps/f1", ts, n, 0,
                           [](const Trajectory& t) { return std::span<const float>(t.step_f1); });
}

Status write_table(hid_t f, const ShardInfo& info, const std::vector<Trajectory>& ts) {
  auto g = h5::create_group(f, "/trajectories");
  if (!g.ok()) return g.status();
  std::vector<std::string> id;
  std::vector<uint64_t> seed, version;
  std::vector<uint32_t> round, steps;
  std::vector<uint8_t> expert, terminal;
  std::vector<int64_t> start;
  std::vector<double> ret;
  std::vector<float> f1, final_state;
  for (const Trajectory& t : ts) {
    start.push_back(start.empty() ? 0 : start.back() + steps.back());
    id.push_back(t.id);
    seed.push_back(t.seed);
    round.push_back(t.round);
    expert.push_back(t.expert_acted);
    version.push_back(t.policy_version);
    steps.push_back(static_cast<uint32_t>(t.steps));
    terminal.push_back(t.terminal);
    ret.push_back(t.episode_return);
    f1.push_back(t.f1);
    final_state.insert(final_state.end(), t.states.end() - info.state_dim, t.states.end());
  }
  const uint64_t n = ts.size();
  PIANOLA_RETURN_IF_ERROR(h5::write_string_column(f, "/trajectories/id", id, n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/seed", seed.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/round", round.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/expert_acted", expert.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/policy_version", version.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/start", start.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/steps", steps.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/terminal", terminal.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/return", ret.data(), n, 0, kFilters));
  PIANOLA_RETURN_IF_ERROR(h5::write_column(f, "/trajectories/f1", f1.data(), n, 0, kFilters));
  return h5::write_column(f, "/trajectories/final_state", final_state.data(), n, info.state_dim, kFilters);
}

// Creates the HDF5 file at `tmp` with the whole shard, and closes it.
Status write_file(const std::string& tmp, const ShardInfo& info, const std::vector<Trajectory>& ts) {
  uint64_t steps = 0;
  for (const Trajectory& t : ts) steps += static_cast<uint64_t>(t.steps);
  auto f = h5::create_file(tmp);
  if (!f.ok()) return f.status();
  PIANOLA_RETURN_IF_ERROR(write_info(f->get(), info, ts.size(), steps));
  PIANOLA_RETURN_IF_ERROR(write_song(f->get(), info.song));
  PIANOLA_RETURN_IF_ERROR(write_config(f->get(), info));
  PIANOLA_RETURN_IF_ERROR(write_steps(f->get(), info, ts, steps));
  PIANOLA_RETURN_IF_ERROR(write_table(f->get(), info, ts));
  if (!f->close()) return h5::error(ErrorCode::kInternal, "cannot close (flush) the HDF5 file");
  return Status::success();
}

Status check_all(const ShardInfo& info, const std::vector<Trajectory>& ts) {
  PIANOLA_RETURN_IF_ERROR(validate_info(info));
  if (ts.empty()) return invalid_argument("no trajectories: a shard holds at least one");
  std::unordered_map<std::string, size_t> seen;
  for (size_t i = 0; i < ts.size(); ++i) {
    PIANOLA_RETURN_IF_ERROR(validate(info, ts[i]));
    if (auto [it, fresh] = seen.emplace(ts[i].id, i); !fresh)
      return invalid_argument("trajectories " + std::to_string(it->second) + " and " + std::to_string(i) +
                              " share the id '" + ts[i].id + "'");
  }
  return Status::success();
}

}  // namespace

const char* build_version() { return PIANOLA_VERSION; }

Status write_shard(const std::string& path, const ShardInfo& info, const std::vector<Trajectory>& trajectories) {
  h5::silence();
  const std::string context = "writing " + path;
  PIANOLA_RETURN_IF_ERROR(check_all(info, trajectories).with_context(context + " (nothing written)"));
  return write_atomically(path, [&](const std::string& tmp) { return write_file(tmp, info, trajectories); })
      .with_context(context);
}

}  // namespace pianola::dataset
