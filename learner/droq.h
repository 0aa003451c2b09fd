// DroQ (SAC with dropout + LayerNorm Q ensembles), in libtorch, kept behind this header so that only
// droq.cpp includes <torch/torch.h> (compile time; STYLE.md point 1).
//
// Networks (facts sheet §10): actor MLP hidden x layers GELU -> mean, log_std heads, tanh-squashed
// Gaussian; num_critics critics, each hidden layer Dense -> Dropout -> LayerNorm -> GELU, then
// Dense(1), input concat(obs, action); target critics by Polyak averaging; learned temperature;
// Xavier-uniform weights, zero biases. One update: critic step on
// y = r + discount * not_done * (min_i Q'_i(s', a') - alpha log pi(a'|s')), actor step on
// mean(alpha log pi - mean_i Q_i), temperature step on alpha * (-log pi - target_entropy).
// Not thread-safe: one agent per learner thread.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "common/archive.h"
#include "common/messages.h"
#include "common/status.h"
#include "learner/droq_config.h"
#include "learner/replay.h"

namespace pianola::learner {

struct UpdateStats {
  float critic_loss = 0, actor_loss = 0, temperature = 0, temperature_loss = 0, q_mean = 0, entropy = 0;
};

class DroqAgent {
 public:
  DroqAgent(const DroqConfig& config, int obs_dim, int act_dim, uint64_t seed);
  ~DroqAgent();
  DroqAgent(const DroqAgent&) = delete;
  DroqAgent& operator=(const DroqAgent&) = delete;

  UpdateStats update(const Batch& batch);
  uint64_t updates() const;

  // The actor's parameters under policy::kArchitecture's names (actors/policy/policy.h).
  std::vector<Tensor> policy_tensors() const;

  // Everything needed to continue exactly: all networks, target critics, optimizer moments and
  // step counts, log temperature, update count, RNG state, and config as "droq.*" metadata.
  Archive save_state() const;
  // Restores save_state(); errors name the missing or mis-shaped tensor, or a config mismatch.
  Status load_state(const Archive& archive);

  // libtorch inference (tests compare the Eigen policy with it).
  void act(std::span<const float> obs, bool deterministic, std::span<float> action);

  // Floating-point operations of one update counted from the matrix multiplies (forward and
  // backward), for `pianola bench learner`.
  double flops_per_update() const;

  const DroqConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::learner
