#include "common/dds/validate.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>

namespace pianola {

namespace {

std::string count_msg(const char* field, size_t got, size_t want) {
  return std::string(field) + " has " + std::to_string(got) + " values, expected " + std::to_string(want);
}

// NaN or infinity: all exponent bits set, i.e. |bits| >= 0x7f800000. The largest |bits| of the span
// is found eight values at a time without a branch per value (a reader validates every float it
// receives: a 32-step batch has 11,808); only a failure looks for where.
Invalid check_finite(const char* field, std::span<const float> v) {
  constexpr uint32_t kAbs = 0x7fffffffu, kInfinity = 0x7f800000u;
  uint32_t lanes[8] = {};
  size_t i = 0;
  for (; i + 8 <= v.size(); i += 8)
    for (size_t k = 0; k < 8; ++k) lanes[k] = std::max(lanes[k], std::bit_cast<uint32_t>(v[i + k]) & kAbs);
  for (; i < v.size(); ++i) lanes[0] = std::max(lanes[0], std::bit_cast<uint32_t>(v[i]) & kAbs);
  if (*std::max_element(lanes, lanes + 8) < kInfinity) return std::nullopt;
  for (size_t j = 0; j < v.size(); ++j)
    if (!std::isfinite(v[j])) return std::string(field) + "[" + std::to_string(j) + "] is not finite";
  return std::nullopt;
}

// A size a sample declares or carries: 1..max (the exact size is the job's).
Invalid check_dim(const char* field, size_t n, size_t max) {
  if (n == 0 || n > max)
    return std::string(field) + " has " + std::to_string(n) + " values, expected 1.." + std::to_string(max);
  return std::nullopt;
}

Invalid require_id(const char* field, const std::string& id) {
  if (id.empty()) return std::string(field) + " is empty";
  return std::nullopt;
}

}  // namespace

Invalid validate(const Note& n) {
  if (n.pitch < 21 || n.pitch > 108)
    return "note pitch " + std::to_string(n.pitch) + " is outside the 88 keys (21..108)";
  if (!std::isfinite(n.onset_s) || !std::isfinite(n.offset_s) || n.onset_s < 0 || n.offset_s < n.onset_s)
    return "note times are invalid (onset " + std::to_string(n.onset_s) + " s, offset " + std::to_string(n.offset_s) +
           " s)";
  return std::nullopt;
}

Invalid validate(const Song& s) {
  if (auto e = require_id("song_id", s.song_id)) return e;
  for (size_t i = 0; i < s.notes.size(); ++i)
    if (auto e = validate(s.notes[i])) return "notes[" + std::to_string(i) + "]: " + *e;
  if (!std::isfinite(s.stretch) || s.stretch <= 0) return "stretch must be > 0";
  return std::nullopt;
}

Invalid validate(const Clip& c) {
  if (c.num_steps == 0) return std::string("clip has no steps");
  return std::nullopt;
}

Invalid validate(const Transition& t) {
  if (auto e = require_id("job_id", t.job_id)) return e;
  // Bounds only: the exact sizes are the job's (JobSpec::state_dim, action_dim), which the learner's
  // subscription checks.
  if (auto e = check_dim("state", t.state.size(), kMaxStateDim)) return e;
  if (auto e = check_dim("action", t.action.size(), kMaxActionDim)) return e;
  if (t.next_state.size() != t.state.size()) return count_msg("next_state", t.next_state.size(), t.state.size());
  if (auto e = check_finite("state", t.state)) return e;
  if (auto e = check_finite("action", t.action)) return e;
  if (auto e = check_finite("next_state", t.next_state)) return e;
  if (!std::isfinite(t.reward)) return std::string("reward is not finite");
  for (size_t i = 0; i < t.action.size(); ++i)
    if (t.action[i] < -1.0f || t.action[i] > 1.0f) return "action[" + std::to_string(i) + "] is outside [-1, 1]";
  return std::nullopt;
}

Invalid validate(const TransitionBatch& b) {
  if (auto e = require_id("job_id", b.job_id)) return e;
  if (b.transitions.empty() || b.transitions.size() > static_cast<size_t>(kMaxTransitionBatch))
    return "batch has " + std::to_string(b.transitions.size()) + " transitions, expected 1.." +
           std::to_string(kMaxTransitionBatch);
  for (size_t i = 0; i < b.transitions.size(); ++i) {
    const Transition& t = b.transitions[i];
    if (auto e = validate(t)) return "transitions[" + std::to_string(i) + "]: " + *e;
    if (t.job_id != b.job_id || t.actor_id != b.actor_id)
      return "transitions[" + std::to_string(i) + "] is of job '" + t.job_id + "' from '" + t.actor_id +
             "', not the batch's '" + b.job_id + "' from '" + b.actor_id + "'";
  }
  return std::nullopt;
}

Invalid validate(const EpisodeStats& e) {
  if (auto err = require_id("job_id", e.job_id)) return err;
  for (float v : {e.f1, e.precision, e.recall, e.sustain_f1})
    if (!(v >= 0.0f && v <= 1.0f)) return std::string("an F1/precision/recall value is outside [0, 1]");
  if (!std::isfinite(e.episode_return)) return std::string("episode_return is not finite");
  return std::nullopt;
}

Invalid validate(const Tensor& t) {
  uint64_t n = 1;
  for (uint32_t d : t.shape) n *= d;
  if (n != t.values.size())
    return "tensor '" + t.name + "' has " + std::to_string(t.values.size()) + " values, its shape needs " +
           std::to_string(n);
  return check_finite(t.name.c_str(), t.values);
}

Invalid validate(const PolicyWeights& w) {
  if (auto e = require_id("job_id", w.job_id)) return e;
  if (w.version == 0) return std::string("version 0 is reserved for 'no weights'");
  for (const auto& t : w.tensors)
    if (auto e = validate(t)) return e;
  return std::nullopt;
}

Invalid validate(const CheckpointManifest& m) {
  if (auto e = require_id("job_id", m.job_id)) return e;
  if (m.chunk_sha256.size() != m.num_chunks) return count_msg("chunk_sha256", m.chunk_sha256.size(), m.num_chunks);
  if (m.chunk_bytes == 0 && m.total_bytes > 0) return std::string("chunk_bytes is 0");
  if (m.chunk_bytes > 0 && (m.total_bytes + m.chunk_bytes - 1) / m.chunk_bytes != m.num_chunks)
    return std::string("num_chunks does not match total_bytes / chunk_bytes");
  return std::nullopt;
}

Invalid validate(const CheckpointChunk& c) {
  if (auto e = require_id("job_id", c.job_id)) return e;
  return std::nullopt;
}

Invalid validate(const LeaseGrant& g) {
  if (auto e = require_id("lease_id", g.lease_id)) return e;
  if (auto e = require_id("job_id", g.job_id)) return e;
  return std::nullopt;
}

Invalid validate(const JobSpec& j) {
  if (auto e = require_id("job_id", j.job_id)) return e;
  if (auto e = check_dim("state_dim", j.state_dim, kMaxStateDim)) return e;
  if (auto e = check_dim("action_dim", j.action_dim, kMaxActionDim)) return e;
  if (auto e = validate(j.song_spec)) return e;
  if (auto e = validate(j.clip_spec)) return e;
  return std::nullopt;
}

Invalid validate(const QueueSubmission& q) {
  if (auto e = require_id("request_id", q.request_id)) return e;
  return std::nullopt;
}

namespace {

// Every value in [lo, hi] (NaN fails).
Invalid check_range(const char* field, std::span<const float> v, float lo, float hi) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!(v[i] >= lo && v[i] <= hi))
      return std::string(field) + "[" + std::to_string(i) + "] = " + std::to_string(v[i]) + " is outside [" +
             std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return std::nullopt;
}

// The per-step columns of a chunk of n steps: sizes that divide into whole rows within the bounds.
Invalid check_labelled_columns(const LabelledSteps& s) {
  const size_t n = s.num_steps;
  if (s.states.size() % (n + 1) != 0)
    return "states has " + std::to_string(s.states.size()) +
           " values, not a multiple of num_steps + 1 = " + std::to_string(n + 1);
  if (auto e = check_dim("state", s.states.size() / (n + 1), kMaxStateDim)) return e;
  if (s.expert_actions.size() % n != 0)
    return "expert_actions has " + std::to_string(s.expert_actions.size()) + " values, not a multiple of num_steps";
  if (auto e = check_dim("action", s.expert_actions.size() / n, kMaxActionDim)) return e;
  if (s.actions.size() != s.expert_actions.size())
    return count_msg("actions", s.actions.size(), s.expert_actions.size());
  if (s.rewards.size() != n) return count_msg("rewards", s.rewards.size(), n);
  if (s.step_f1.size() != n) return count_msg("step_f1", s.step_f1.size(), n);
  if (auto e = check_finite("states", s.states)) return e;
  if (auto e = check_finite("rewards", s.rewards)) return e;
  if (auto e = check_range("expert_actions", s.expert_actions, -1.0f, 1.0f)) return e;
  if (auto e = check_range("actions", s.actions, -1.0f, 1.0f)) return e;
  return check_range("step_f1", s.step_f1, 0.0f, 1.0f);
}

}  // namespace

Invalid validate(const LabelledSteps& s) {
  if (auto e = require_id("job_id", s.job_id)) return e;
  if (auto e = require_id("trajectory_id", s.trajectory_id)) return e;
  if (s.num_steps == 0 || s.num_steps > static_cast<uint32_t>(kMaxLabelledChunk))
    return "chunk has " + std::to_string(s.num_steps) + " steps, expected 1.." + std::to_string(kMaxLabelledChunk);
  if (s.first_step > (1u << 21)) return "first_step " + std::to_string(s.first_step) + " is past any song";
  if (auto e = check_labelled_columns(s)) return e;
  if (!s.last) return std::nullopt;
  if (s.total_steps != s.first_step + s.num_steps)
    return "the last chunk ends at step " + std::to_string(s.first_step + s.num_steps) + " but total_steps is " +
           std::to_string(s.total_steps);
  if (!std::isfinite(s.episode_return)) return std::string("episode_return is not finite");
  if (!(s.f1 >= 0.0f && s.f1 <= 1.0f)) return std::string("f1 is outside [0, 1]");
  if (!(s.expert_f1 >= 0.0f && s.expert_f1 <= 1.0f)) return std::string("expert_f1 is outside [0, 1]");
  return std::nullopt;
}

Invalid validate(const DatasetAck& a) {
  if (auto e = require_id("job_id", a.job_id)) return e;
  for (size_t i = 0; i < a.trajectory_ids.size(); ++i)
    if (a.trajectory_ids[i].empty()) return "trajectory_ids[" + std::to_string(i) + "] is empty";
  return std::nullopt;
}

Invalid validate(const ExpertVerdict& v) {
  if (auto e = require_id("job_id", v.job_id)) return e;
  if (!(v.expert_f1 >= 0.0f && v.expert_f1 <= 1.0f)) return std::string("expert_f1 is outside [0, 1]");
  if (!v.accepted && v.reason.empty()) return std::string("a refusal has no reason");
  return std::nullopt;
}

}  // namespace pianola
