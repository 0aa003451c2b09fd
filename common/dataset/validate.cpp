// validate_info and validate (common/dataset/dataset.h): the rules every shard obeys, shared by the
// writer and the reader.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "common/dataset/dataset.h"
#include "common/music/trajectory.h"

namespace pianola::dataset {
namespace {

Status check_string(const std::string& field, const std::string& value, bool required) {
  if (required && value.empty()) return invalid_argument(field + " is empty");
  if (value.find('\0') != std::string::npos) return invalid_argument(field + " contains a NUL byte");
  if (value.size() > kMaxStringBytes)
    return invalid_argument(field + " is " + std::to_string(value.size()) + " bytes long; at most " +
                            std::to_string(kMaxStringBytes) + " are stored");
  return Status::success();
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// Every value of `values` finite and within [lo, hi]; `rows` x `cols` as row-major (cols >= 1).
Status check_range(const std::string& field, const std::vector<float>& values, size_t cols, float lo, float hi) {
  for (size_t i = 0; i < values.size(); ++i) {
    const float v = values[i];
    if (std::isfinite(v) && v >= lo && v <= hi) continue;
    const std::string at = cols > 1 ? "[" + std::to_string(i / cols) + "][" + std::to_string(i % cols) + "]"
                                    : "[" + std::to_string(i) + "]";
    if (!std::isfinite(v)) return invalid_argument(field + at + " is " + number(v) + "; values must be finite");
    return invalid_argument(field + at + " is " + number(v) + ", outside [" + number(lo) + ", " + number(hi) + "]");
  }
  return Status::success();
}

Status check_size(const std::string& field, size_t got, size_t want, const std::string& why) {
  if (got == want) return Status::success();
  return invalid_argument(field + " has " + std::to_string(got) + " values; expected " + std::to_string(want) + " (" +
                          why + ")");
}

Status check_sizes(const ShardInfo& info, const Trajectory& t) {
  const size_t n = static_cast<size_t>(t.steps), sd = info.state_dim, ad = info.action_dim;
  PIANOLA_RETURN_IF_ERROR(check_size("states", t.states.size(), (n + 1) * sd, "(steps + 1) x state_dim"));
  PIANOLA_RETURN_IF_ERROR(check_size("expert_actions", t.expert_actions.size(), n * ad, "steps x action_dim"));
  PIANOLA_RETURN_IF_ERROR(check_size("actions", t.actions.size(), n * ad, "steps x action_dim"));
  PIANOLA_RETURN_IF_ERROR(check_size("rewards", t.rewards.size(), n, "one per step"));
  return check_size("step_f1", t.step_f1.size(), n, "one per step");
}

Status check_values(const ShardInfo& info, const Trajectory& t) {
  constexpr float kInf = INFINITY;
  PIANOLA_RETURN_IF_ERROR(check_range("states", t.states, info.state_dim, -kInf, kInf));
  PIANOLA_RETURN_IF_ERROR(check_range("expert_actions", t.expert_actions, info.action_dim, -1, 1));
  PIANOLA_RETURN_IF_ERROR(check_range("actions", t.actions, info.action_dim, -1, 1));
  PIANOLA_RETURN_IF_ERROR(check_range("rewards", t.rewards, 1, -kInf, kInf));
  PIANOLA_RETURN_IF_ERROR(check_range("step_f1", t.step_f1, 1, 0, 1));
  PIANOLA_RETURN_IF_ERROR(check_range("f1", {t.f1}, 1, 0, 1));
  if (!std::isfinite(t.episode_return)) return invalid_argument("episode_return is " + number(t.episode_return));
  double sum = 0, scale = 1;
  for (float r : t.rewards) {
    sum += r;
    scale += std::fabs(r);
  }
  if (std::fabs(sum - t.episode_return) > 1e-3 * scale)
    return invalid_argument("episode_return is " + number(t.episode_return) + " but the rewards sum to " + number(sum));
  return Status::success();
}

Status check_trajectory(const ShardInfo& info, const Trajectory& t) {
  PIANOLA_RETURN_IF_ERROR(check_string("id", t.id, true));
  if (t.steps < 1 || static_cast<uint32_t>(t.steps) > info.clip.num_steps)
    return invalid_argument("steps is " + std::to_string(t.steps) + "; a trajectory of this clip has 1.." +
                            std::to_string(info.clip.num_steps) + " steps");
  if (t.expert_acted != (t.round == 0))
    return invalid_argument("round " + std::to_string(t.round) + " with expert_acted " +
                            (t.expert_acted ? "true" : "false") +
                            ": round 0 (and only round 0) is the expert's warm-up");
  if (t.expert_acted && t.policy_version != 0)
    return invalid_argument("policy_version is " + std::to_string(t.policy_version) + " for an expert trajectory (0)");
  PIANOLA_RETURN_IF_ERROR(check_sizes(info, t));
  return check_values(info, t);
}

Status check_info_strings(const ShardInfo& info) {
  PIANOLA_RETURN_IF_ERROR(check_string("job_id", info.job_id, true));
  PIANOLA_RETURN_IF_ERROR(check_string("hand", info.hand, true));
  PIANOLA_RETURN_IF_ERROR(check_string("expert_job_id", info.expert_job_id, false));
  PIANOLA_RETURN_IF_ERROR(check_string("expert_sha256", info.expert_sha256, false));
  PIANOLA_RETURN_IF_ERROR(check_string("pianola_version", info.pianola_version, false));
  PIANOLA_RETURN_IF_ERROR(check_string("song.song_id", info.song.song_id, true));
  PIANOLA_RETURN_IF_ERROR(check_string("song.title", info.song.title, false));
  PIANOLA_RETURN_IF_ERROR(check_string("song.source", info.song.source, false));
  for (size_t i = 0; i < info.config.size(); ++i) {
    const auto& [key, value] = info.config[i];
    PIANOLA_RETURN_IF_ERROR(check_string("config key", key, true));
    PIANOLA_RETURN_IF_ERROR(check_string("config value of '" + key + "'", value, false));
    if (i > 0 && !(info.config[i - 1].first < key))
      return invalid_argument("config keys are not sorted and unique: '" + info.config[i - 1].first + "' before '" +
                              key + "'");
  }
  return Status::success();
}

}  // namespace

Status validate_info(const ShardInfo& info) {
  PIANOLA_RETURN_IF_ERROR(check_info_strings(info).with_context("shard info"));
  auto fail = [](const std::string& m) { return invalid_argument("shard info: " + m); };
  if (info.state_dim < 1 || info.state_dim > static_cast<uint32_t>(kMaxStateDim))
    return fail("state_dim is " + std::to_string(info.state_dim) + "; expected 1.." + std::to_string(kMaxStateDim));
  if (info.action_dim < 1 || info.action_dim > static_cast<uint32_t>(kMaxActionDim))
    return fail("action_dim is " + std::to_string(info.action_dim) + "; expected 1.." + std::to_string(kMaxActionDim));
  if (!std::isfinite(info.control_dt) || info.control_dt <= 0)
    return fail("control_dt is " + number(info.control_dt) + "; expected a time in seconds > 0");
  if (!(info.expert_f1 >= 0 && info.expert_f1 <= 1)) return fail("expert_f1 is " + number(info.expert_f1));
  music::TrajectoryOptions options;
  options.control_dt = info.control_dt;
  auto clip = music::clip_trajectory(info.song, info.clip, options);
  if (!clip.ok()) return clip.status().with_context("shard info: the clip does not fit the song");
  return Status::success();
}

Status validate(const ShardInfo& info, const Trajectory& trajectory) {
  return check_trajectory(info, trajectory).with_context("trajectory '" + trajectory.id + "'");
}

}  // namespace pianola::dataset
