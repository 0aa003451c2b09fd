#include "learner/replay.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

namespace pianola::learner {
namespace {

bool all_finite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

std::string where(const Transition& t) {
  return "transition (job '" + t.job_id + "', actor '" + t.actor_id + "', episode " + std::to_string(t.episode) +
         ", step " + std::to_string(t.step) + ")";
}

}  // namespace

ReplayBuffer::ReplayBuffer(int64_t capacity, std::shared_ptr<const music::NoteTrajectory> trajectory, int state_dim,
                           int act_dim)
    : capacity_(capacity), trajectory_(std::move(trajectory)), state_dim_(state_dim), act_dim_(act_dim) {
  PIANOLA_CHECK(capacity_ >= 1, "replay capacity must be >= 1");
  PIANOLA_CHECK(trajectory_ != nullptr && trajectory_->num_steps() > 0, "replay needs a non-empty trajectory");
  PIANOLA_CHECK(state_dim_ > 0 && act_dim_ > 0, "replay needs positive state and action sizes");
  const auto cap = static_cast<size_t>(capacity_);
  states_.reserve(cap * static_cast<size_t>(state_dim_));
  next_states_.reserve(cap * static_cast<size_t>(state_dim_));
  actions_.reserve(cap * static_cast<size_t>(act_dim_));
  rewards_.reserve(cap);
  steps_.reserve(cap);
  terminal_.reserve(cap);

  const int n = trajectory_->num_steps();
  goal_rows_.assign(static_cast<size_t>(n + music::kLookahead) * music::kGoalRowDim, 0.0f);
  for (int t = 0; t < n; ++t) {
    const music::GoalStep& g = trajectory_->step(t);
    float* r = goal_rows_.data() + static_cast<size_t>(t) * music::kGoalRowDim;
    for (int k = 0; k < music::kNumKeys; ++k) r[k] = g.keys[static_cast<size_t>(k)] ? 1.0f : 0.0f;
    r[music::kNumKeys] = g.sustain ? 1.0f : 0.0f;
  }
}

Status ReplayBuffer::add(const Transition& t) {
  auto size_error = [&](const char* what, size_t got, int want) {
    return invalid_argument(where(t) + ": " + what + " has " + std::to_string(got) + " floats, expected " +
                            std::to_string(want));
  };
  if (t.state.size() != static_cast<size_t>(state_dim_)) return size_error("state", t.state.size(), state_dim_);
  if (t.next_state.size() != static_cast<size_t>(state_dim_))
    return size_error("next_state", t.next_state.size(), state_dim_);
  if (t.action.size() != static_cast<size_t>(act_dim_)) return size_error("action", t.action.size(), act_dim_);
  if (t.step >= static_cast<uint32_t>(trajectory_->num_steps()))
    return invalid_argument(where(t) + ": step " + std::to_string(t.step) + " is past the clip's " +
                            std::to_string(trajectory_->num_steps()) + " steps (another clip or song?)");
  if (!all_finite(t.state)) return invalid_argument(where(t) + ": state has a non-finite value");
  if (!all_finite(t.next_state)) return invalid_argument(where(t) + ": next_state has a non-finite value");
  if (!all_finite(t.action)) return invalid_argument(where(t) + ": action has a non-finite value");
  if (!std::isfinite(t.reward)) return invalid_argument(where(t) + ": reward is not finite");

  std::lock_guard<std::mutex> lock(mu_);
  const auto sd = static_cast<size_t>(state_dim_), ad = static_cast<size_t>(act_dim_);
  if (size_ < capacity_) {
    states_.insert(states_.end(), t.state.begin(), t.state.end());
    next_states_.insert(next_states_.end(), t.next_state.begin(), t.next_state.end());
    actions_.insert(actions_.end(), t.action.begin(), t.action.end());
    rewards_.push_back(t.reward);
    steps_.push_back(t.step);
    terminal_.push_back(t.terminal ? 1 : 0);
    ++size_;
  } else {
    const auto i = static_cast<size_t>(next_);
    std::copy(t.state.begin(), t.state.end(), states_.begin() + static_cast<std::ptrdiff_t>(i * sd));
    std::copy(t.next_state.begin(), t.next_state.end(), next_states_.begin() + static_cast<std::ptrdiff_t>(i * sd));
    std::copy(t.action.begin(), t.action.end(), actions_.begin() + static_cast<std::ptrdiff_t>(i * ad));
    rewards_[i] = t.reward;
    steps_[i] = t.step;
    terminal_[i] = t.terminal ? 1 : 0;
  }
  next_ = (next_ + 1) % capacity_;
  ++added_;
  return {};
}

int64_t ReplayBuffer::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return size_;
}

int64_t ReplayBuffer::total_added() const {
  std::lock_guard<std::mutex> lock(mu_);
  return added_;
}

void ReplayBuffer::sample(int batch_size, std::mt19937_64& rng, Batch& out) const {
  PIANOLA_CHECK(batch_size > 0, "sample of an empty batch");
  const int od = obs_dim();
  const auto bs = static_cast<size_t>(batch_size), sd = static_cast<size_t>(state_dim_),
             ad = static_cast<size_t>(act_dim_), odz = static_cast<size_t>(od);
  out.size = batch_size;
  out.obs_dim = od;
  out.act_dim = act_dim_;
  out.obs.resize(bs * odz);
  out.next_obs.resize(bs * odz);
  out.action.resize(bs * ad);
  out.reward.resize(bs);
  out.not_done.resize(bs);

  const int n = trajectory_->num_steps();
  auto window = [&](int t) {
    return goal_rows_.data() + static_cast<size_t>(music::observation_goal_step(t, n)) * music::kGoalRowDim;
  };
  std::lock_guard<std::mutex> lock(mu_);
  PIANOLA_CHECK(size_ > 0, "sample from an empty replay buffer");
  std::uniform_int_distribution<int64_t> pick(0, size_ - 1);
  for (size_t b = 0; b < bs; ++b) {
    const auto i = static_cast<size_t>(pick(rng));
    const int step = static_cast<int>(steps_[i]);
    float* o = out.obs.data() + b * odz;
    float* no = out.next_obs.data() + b * odz;
    std::memcpy(o, window(step), sizeof(float) * music::kGoalDim);
    std::memcpy(o + music::kGoalDim, states_.data() + i * sd, sizeof(float) * sd);
    std::memcpy(no, window(step + 1), sizeof(float) * music::kGoalDim);
    std::memcpy(no + music::kGoalDim, next_states_.data() + i * sd, sizeof(float) * sd);
    std::memcpy(out.action.data() + b * ad, actions_.data() + i * ad, sizeof(float) * ad);
    out.reward[b] = rewards_[i];
    out.not_done[b] = terminal_[i] ? 0.0f : 1.0f;
  }
}

}  // namespace pianola::learner
