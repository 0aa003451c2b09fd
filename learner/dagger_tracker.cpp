#include "learner/dagger_tracker.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "common/config.h"

namespace pianola::learner {

void DaggerTracker::record(const LabelledSteps& c) {
  std::lock_guard lock(mu_);
  if (!c.last || !seen_.insert(c.trajectory_id).second) return;
  ++s_.trajectories;
  s_.expert_f1 = c.expert_f1;
  if (!acked_.contains(c.trajectory_id)) unacked_.insert(c.trajectory_id);
  if (c.expert_acted) {
    ++s_.expert_trajectories;
    expert_return_sum_ += c.episode_return;
    s_.expert_return = expert_return_sum_ / static_cast<double>(s_.expert_trajectories);
    s_.target_return = config_.target_return_fraction * s_.expert_return;
    return;
  }
  const bool first = s_.trajectories == s_.expert_trajectories + 1;
  s_.best_student_return = first ? c.episode_return : std::max(s_.best_student_return, c.episode_return);
  s_.best_student_f1 = std::max(s_.best_student_f1, c.f1);
  if (s_.expert_trajectories > 0 && c.episode_return >= s_.target_return) s_.reached_return = true;
  update_reached_locked();
}

void DaggerTracker::record_eval(float f1) {
  std::lock_guard lock(mu_);
  s_.best_student_eval_f1 = std::max(s_.best_student_eval_f1, f1);
  update_reached_locked();
}

void DaggerTracker::update_reached_locked() {
  s_.target_f1 = config_.target_f1_fraction * s_.expert_f1;
  const bool f1_ok =
      config_.target_f1_fraction == 0 || (s_.expert_trajectories > 0 && s_.best_student_eval_f1 >= s_.target_f1);
  s_.reached = s_.reached_return && f1_ok;
}

void DaggerTracker::record_verdict(const ExpertVerdict& v) {
  std::lock_guard lock(mu_);
  if (!v.accepted && refusal_.empty()) refusal_ = "collector " + v.collector_id + " refused the expert: " + v.reason;
  recorded_cv_.notify_all();
}

std::string DaggerTracker::refusal() const {
  std::lock_guard lock(mu_);
  return refusal_;
}

void DaggerTracker::acknowledge(const DatasetAck& ack) {
  std::lock_guard lock(mu_);
  for (const std::string& id : ack.trajectory_ids) {
    acked_.insert(id);
    unacked_.erase(id);
  }
  s_.recorded = std::max<uint64_t>(s_.recorded, ack.trajectories);
  recorded_cv_.notify_all();
}

DaggerTracker::Snapshot DaggerTracker::snapshot() const {
  std::lock_guard lock(mu_);
  Snapshot s = s_;
  s.unrecorded = unacked_.size();
  return s;
}

bool DaggerTracker::reached() const {
  std::lock_guard lock(mu_);
  return s_.reached;
}

bool DaggerTracker::budget_spent() const {
  std::lock_guard lock(mu_);
  return static_cast<int64_t>(s_.trajectories) >= config_.max_trajectories;
}

bool DaggerTracker::all_recorded() const {
  std::lock_guard lock(mu_);
  return !config_.require_recorder || unacked_.empty();
}

std::map<std::string, std::string> DaggerTracker::to_metadata() const {
  std::lock_guard lock(mu_);
  using config::format_double;
  const auto d = [](double v) { return format_double(v, config::DoubleFormat::kShortest); };
  return {{"dagger_state.trajectories", std::to_string(s_.trajectories)},
          {"dagger_state.expert_trajectories", std::to_string(s_.expert_trajectories)},
          {"dagger_state.expert_return_sum", d(expert_return_sum_)},
          {"dagger_state.best_student_return", d(s_.best_student_return)},
          {"dagger_state.best_student_f1", d(s_.best_student_f1)},
          {"dagger_state.expert_f1", d(s_.expert_f1)},
          {"dagger_state.best_student_eval_f1", d(s_.best_student_eval_f1)}};
}

Status DaggerTracker::restore(const std::map<std::string, std::string>& metadata) {
  const auto number = [&](const char* key, double& out) -> Status {
    const auto it = metadata.find(key);
    if (it == metadata.end()) return Status::success();
    char* end = nullptr;
    out = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str() || *end != '\0' || !std::isfinite(out) || out < -1e300)
      return corrupt(std::string("checkpoint key ") + key + " = '" + it->second + "' is not a number");
    return Status::success();
  };
  double trajectories = 0, expert = 0, sum = 0, best = 0, best_f1 = 0, best_eval_f1 = 0, expert_f1 = 0;
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.trajectories", trajectories));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.expert_trajectories", expert));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.expert_return_sum", sum));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.best_student_return", best));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.best_student_f1", best_f1));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.expert_f1", expert_f1));
  PIANOLA_RETURN_IF_ERROR(number("dagger_state.best_student_eval_f1", best_eval_f1));
  if (trajectories < 0 || expert < 0 || expert > trajectories)
    return corrupt("checkpoint keys dagger_state.trajectories / expert_trajectories are inconsistent");
  std::lock_guard lock(mu_);
  s_.trajectories = static_cast<uint64_t>(trajectories);
  s_.expert_trajectories = static_cast<uint64_t>(expert);
  expert_return_sum_ = sum;
  s_.expert_return = expert > 0 ? sum / expert : 0;
  s_.target_return = config_.target_return_fraction * s_.expert_return;
  s_.best_student_return = best;
  s_.best_student_f1 = static_cast<float>(best_f1);
  s_.best_student_eval_f1 = static_cast<float>(best_eval_f1);
  s_.expert_f1 = static_cast<float>(expert_f1);
  s_.reached_return = trajectories > expert && expert > 0 && best >= s_.target_return;
  update_reached_locked();
  return Status::success();
}

bool DaggerTracker::wait_all_recorded(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mu_);
  return recorded_cv_.wait_for(lock, timeout, [&] { return !config_.require_recorder || unacked_.empty(); });
}

}  // namespace pianola::learner
