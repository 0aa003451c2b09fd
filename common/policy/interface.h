// The interface every policy network implements, whatever its architecture (common/policy/registry.h
// lists them and loads one by name). Actors, evaluators and collectors hold a Policy and never name
// the network behind it.
//
// Non-virtual public interface: the size checks live here once, the networks implement the do_*
// hooks. Not thread-safe unless an implementation says so (networks keep work buffers); one per
// stepping thread.
#pragma once

#include <random>
#include <span>

#include "common/status.h"

namespace pianola::policy {

class Policy {
 public:
  virtual ~Policy() = default;

  virtual int observation_dim() const = 0;
  virtual int action_dim() const = 0;

  // The deterministic action (for evaluation), each component in [-1, 1]. obs.size() must be
  // observation_dim() and action.size() action_dim() (PIANOLA_CHECK: a mismatch is a bug; check the
  // dimensions against the task when the policy is loaded).
  void mean_action(std::span<const float> obs, std::span<float> action) {
    check_sizes(obs, action);
    do_mean_action(obs, action);
  }
  // An exploration action, each component in [-1, 1], whose randomness comes from `rng` only: the
  // same weights, obs and rng state give the same action. Same size rules as mean_action.
  void sample_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
    check_sizes(obs, action);
    do_sample_action(obs, rng, action);
  }

 protected:
  Policy() = default;
  Policy(Policy&&) noexcept = default;
  Policy& operator=(Policy&&) noexcept = default;

 private:
  void check_sizes(std::span<const float> obs, std::span<float> action) const {
    PIANOLA_CHECK(obs.size() == static_cast<size_t>(observation_dim()), "observation size mismatch");
    PIANOLA_CHECK(action.size() == static_cast<size_t>(action_dim()), "action size mismatch");
  }
  virtual void do_mean_action(std::span<const float> obs, std::span<float> action) = 0;
  virtual void do_sample_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) = 0;
};

}  // namespace pianola::policy
