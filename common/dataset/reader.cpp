// read_shard (common/dataset/dataset.h): every object of the layout read and checked.
#include <cerrno>
#include <cstring>
#include <sys/stat.h>
#include <unordered_set>

#include "common/dataset/dataset.h"
#include "common/dataset/h5.h"

namespace pianola::dataset {
namespace {

// The /trajectories columns, as stored.
struct Table {
  std::vector<std::string> id;
  std::vector<uint64_t> seed, version;
  std::vector<uint32_t> round, steps;
  std::vector<uint8_t> expert, terminal;
  std::vector<int64_t> start;
  std::vector<double> ret;
  std::vector<float> f1, final_state;
};

Status check_format(hid_t f) {
  if (!h5::has_attr(f, "/", "format"))
    return corrupt("not a pianola RP1M++ shard: the root group has no 'format' attribute (it holds " +
                   h5::root_members(f) + "); shards are written by pianola's dataset writer");
  auto format = h5::read_string_attr(f, "/", "format");
  if (!format.ok()) return format.status();
  if (*format != kFormat)
    return corrupt("not a pianola RP1M++ shard: its format attribute is '" + *format + "', not '" + kFormat + "'");
  auto version = h5::read_attr<uint32_t>(f, "/", "schema_version");
  if (!version.ok()) return version.status();
  if (*version == kSchemaVersion) return Status::success();
  auto writer = h5::read_string_attr(f, "/", "pianola_version");
  const std::string by = writer.ok() ? " (written by pianola " + *writer + ")" : "";
  const std::string todo = *version > kSchemaVersion ? "read it with a pianola that knows schema version " +
                                                           std::to_string(*version) + ", or upgrade this one"
                                                     : "convert it with the pianola that wrote it";
  return invalid_argument("schema version " + std::to_string(*version) + by + ", but this build of pianola reads " +
                          "schema version " + std::to_string(kSchemaVersion) + ": " + todo);
}

template <class T>
Status attr(hid_t f, const char* name, T& out) {
  auto v = h5::read_attr<T>(f, "/", name);
  if (!v.ok()) return v.status();
  out = *v;
  return Status::success();
}

Status string_attr(hid_t f, const std::string& object, const char* name, std::string& out) {
  auto v = h5::read_string_attr(f, object, name);
  if (!v.ok()) return v.status();
  out = std::move(*v);
  return Status::success();
}

Status read_song(hid_t f, Song& song) {
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/song", "song_id", song.song_id));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/song", "title", song.title));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/song", "source", song.source));
  auto stretch = h5::read_attr<double>(f, "/song", "stretch");
  if (!stretch.ok()) return stretch.status();
  song.stretch = *stretch;
  auto notes = h5::shape(f, "/song/note_pitch");
  auto events = h5::shape(f, "/song/sustain_time_s");
  if (!notes.ok()) return notes.status();
  if (!events.ok()) return events.status();
  const std::string k = "as /song/note_pitch", s = "as /song/sustain_time_s";
  auto pitch = h5::read_column<uint8_t>(f, "/song/note_pitch", notes->rows, 0, k);
  auto velocity = h5::read_column<uint8_t>(f, "/song/note_velocity", notes->rows, 0, k);
  auto onset = h5::read_column<double>(f, "/song/note_onset_s", notes->rows, 0, k);
  auto offset = h5::read_column<double>(f, "/song/note_offset_s", notes->rows, 0, k);
  auto time = h5::read_column<double>(f, "/song/sustain_time_s", events->rows, 0, s);
  auto value = h5::read_column<uint8_t>(f, "/song/sustain_value", events->rows, 0, s);
  for (const Status& st :
       {pitch.status(), velocity.status(), onset.status(), offset.status(), time.status(), value.status()})
    if (!st.ok()) return st;
  for (size_t i = 0; i < pitch->size(); ++i)
    song.notes.push_back({(*pitch)[i], (*velocity)[i], (*onset)[i], (*offset)[i]});
  for (size_t i = 0; i < time->size(); ++i) song.sustain.push_back({(*time)[i], (*value)[i]});
  return Status::success();
}

Status read_config(hid_t f, ShardInfo& info) {
  auto cells = h5::read_string_column(f, "/config", h5::kAnyRows, 2, "");
  if (!cells.ok()) return cells.status();
  for (size_t i = 0; i + 1 < cells->size(); i += 2) info.config.emplace_back((*cells)[i], (*cells)[i + 1]);
  return Status::success();
}

Result<ShardInfo> read_info(hid_t f) {
  ShardInfo info;
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "pianola_version", info.pianola_version));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "job_id", info.job_id));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "hand", info.hand));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "expert_job_id", info.expert_job_id));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "expert_sha256", info.expert_sha256));
  PIANOLA_RETURN_IF_ERROR(string_attr(f, "/", "clip_song_id", info.clip.song_id));
  PIANOLA_RETURN_IF_ERROR(attr(f, "control_dt", info.control_dt));
  PIANOLA_RETURN_IF_ERROR(attr(f, "state_dim", info.state_dim));
  PIANOLA_RETURN_IF_ERROR(attr(f, "action_dim", info.action_dim));
  PIANOLA_RETURN_IF_ERROR(attr(f, "expert_version", info.expert_version));
  PIANOLA_RETURN_IF_ERROR(attr(f, "expert_f1", info.expert_f1));
  PIANOLA_RETURN_IF_ERROR(attr(f, "clip_index", info.clip.index));
  PIANOLA_RETURN_IF_ERROR(attr(f, "clip_start_step", info.clip.start_step));
  PIANOLA_RETURN_IF_ERROR(attr(f, "clip_num_steps", info.clip.num_steps));
  PIANOLA_RETURN_IF_ERROR(read_song(f, info.song));
  PIANOLA_RETURN_IF_ERROR(read_config(f, info));
  info.schema_version = kSchemaVersion;
  PIANOLA_RETURN_IF_ERROR(validate_info(info).with_context("the file's info is invalid"));
  return info;
}

template <class T>
Status column(hid_t f, const char* name, uint64_t rows, uint64_t cols, const std::string& why, std::vector<T>& out) {
  auto v = h5::read_column<T>(f, name, rows, cols, why);
  if (!v.ok()) return v.status();
  out = std::move(*v);
  return Status::success();
}

Result<Table> read_table(hid_t f, const ShardInfo& info) {
  uint64_t count = 0;
  PIANOLA_RETURN_IF_ERROR(attr(f, "num_trajectories", count));
  const std::string why = "the root's num_trajectories";
  Table t;
  auto id = h5::read_string_column(f, "/trajectories/id", count, 0, why);
  if (!id.ok()) return id.status();
  t.id = std::move(*id);
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/seed", count, 0, why, t.seed));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/round", count, 0, why, t.round));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/expert_acted", count, 0, why, t.expert));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/policy_version", count, 0, why, t.version));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/start", count, 0, why, t.start));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/steps", count, 0, why, t.steps));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/terminal", count, 0, why, t.terminal));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/return", count, 0, why, t.ret));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/f1", count, 0, why, t.f1));
  PIANOLA_RETURN_IF_ERROR(column(f, "/trajectories/final_state", count, info.state_dim, why, t.final_state));
  if (count == 0) return corrupt("the shard holds no trajectories (a writer never writes an empty shard)");
  return t;
}

// start[0] == 0, start[i + 1] == start[i] + steps[i], the end == the root's num_steps.
Status check_offsets(const Table& t, const ShardInfo& info, uint64_t num_steps) {
  int64_t end = 0;
  for (size_t i = 0; i < t.start.size(); ++i) {
    if (t.start[i] != end)
      return corrupt("/trajectories/start[" + std::to_string(i) + "] is " + std::to_string(t.start[i]) +
                     "; trajectories are contiguous, so it must be " + std::to_string(end) +
                     " (the previous start + steps): the offsets are damaged");
    if (t.steps[i] < 1 || t.steps[i] > info.clip.num_steps)
      return corrupt("/trajectories/steps[" + std::to_string(i) + "] is " + std::to_string(t.steps[i]) +
                     "; expected 1.." + std::to_string(info.clip.num_steps));
    end += t.steps[i];
  }
  if (static_cast<uint64_t>(end) != num_steps)
    return corrupt("the trajectories cover " + std::to_string(end) + " steps but the root's num_steps is " +
                   std::to_string(num_steps));
  return Status::success();
}

// The /steps columns.
struct Steps {
  std::vector<float> state, expert, action, reward, f1;
};

Result<Steps> read_steps(hid_t f, const ShardInfo& info, uint64_t n) {
  const std::string why = "the sum of /trajectories/steps";
  Steps s;
  PIANOLA_RETURN_IF_ERROR(column(f, "/steps/state", n, info.state_dim, why, s.state));
  PIANOLA_RETURN_IF_ERROR(column(f, "/steps/expert_action", n, info.action_dim, why, s.expert));
  PIANOLA_RETURN_IF_ERROR(column(f, "/steps/action", n, info.action_dim, why, s.action));
  PIANOLA_RETURN_IF_ERROR(column(f, "/steps/reward", n, 0, why, s.reward));
  PIANOLA_RETURN_IF_ERROR(column(f, "/steps/f1", n, 0, why, s.f1));
  return s;
}

template <class T>
std::vector<T> rows(const std::vector<T>& v, size_t first, size_t count, size_t width) {
  return std::vector<T>(v.begin() + static_cast<std::ptrdiff_t>(first * width),
                        v.begin() + static_cast<std::ptrdiff_t>((first + count) * width));
}

Trajectory assemble(const Table& t, const Steps& s, const ShardInfo& info, size_t i) {
  const size_t first = static_cast<size_t>(t.start[i]), n = t.steps[i], sd = info.state_dim, ad = info.action_dim;
  Trajectory out;
  out.id = t.id[i];
  out.seed = t.seed[i];
  out.round = t.round[i];
  out.expert_acted = t.expert[i] != 0;
  out.policy_version = t.version[i];
  out.steps = static_cast<int>(n);
  out.states = rows(s.state, first, n, sd);
  out.states.insert(out.states.end(), t.final_state.begin() + static_cast<std::ptrdiff_t>(i * sd),
                    t.final_state.begin() + static_cast<std::ptrdiff_t>((i + 1) * sd));
  out.expert_actions = rows(s.expert, first, n, ad);
  out.actions = rows(s.action, first, n, ad);
  out.rewards = rows(s.reward, first, n, 1);
  out.step_f1 = rows(s.f1, first, n, 1);
  out.terminal = t.terminal[i] != 0;
  out.episode_return = t.ret[i];
  out.f1 = t.f1[i];
  return out;
}

Result<Shard> read_contents(hid_t f) {
  PIANOLA_RETURN_IF_ERROR(check_format(f));
  auto info = read_info(f);
  if (!info.ok()) return info.status();
  auto table = read_table(f, *info);
  if (!table.ok()) return table.status();
  uint64_t num_steps = 0;
  PIANOLA_RETURN_IF_ERROR(attr(f, "num_steps", num_steps));
  PIANOLA_RETURN_IF_ERROR(check_offsets(*table, *info, num_steps));
  auto steps = read_steps(f, *info, num_steps);
  if (!steps.ok()) return steps.status();
  Shard shard;
  shard.info = std::move(*info);
  std::unordered_set<std::string> ids;
  for (size_t i = 0; i < table->id.size(); ++i) {
    Trajectory t = assemble(*table, *steps, shard.info, i);
    const std::string where = "trajectory " + std::to_string(i) + " (rows " + std::to_string(table->start[i]) + ".." +
                              std::to_string(table->start[i] + t.steps - 1) + " of /steps)";
    if (!ids.insert(t.id).second) return corrupt(where + ": the id '" + t.id + "' appears twice");
    if (Status st = validate(shard.info, t); !st.ok()) return corrupt(where + ": " + st.message());
    shard.trajectories.push_back(std::move(t));
  }
  return shard;
}

}  // namespace

Result<Shard> read_shard(const std::string& path) {
  h5::silence();
  const std::string context = "reading " + path;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const std::string why = std::strerror(errno);
    return errno == ENOENT ? not_found(context + ": no such file") : internal_error(context + ": " + why);
  }
  if (S_ISDIR(st.st_mode)) return invalid_argument(context + ": it is a directory (list_shards finds its shards)");
  auto f = h5::open_file(path, false);
  if (!f.ok()) return f.status().with_context(context);
  auto shard = read_contents(f->get());
  if (!shard.ok()) return shard.status().with_context(context);
  shard->path = path;
  return shard;
}

}  // namespace pianola::dataset
