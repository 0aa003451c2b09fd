// The behaviour-cloning student of DAgger (facts sheet §2, Alg. 2), in libtorch, kept behind this
// header so that only bc.cpp includes libtorch headers (as learner/droq.h).
//
// Network: exactly common/policy/policy.h's kArchitecture (obs -> layers x (Linear hidden + exact
// GELU) -> Linear mean head and Linear log_std head, log_std clipped to [bc.log_std_min,
// bc.log_std_max], action tanh(mean + std * eps)), with its tensor names, so actors and collectors
// run the student with the Eigen MlpPolicy unchanged. Xavier-uniform weights, zero biases (as the
// DroQ actor).
//
// Loss: the negative log-likelihood of the expert's action under the tanh-squashed Gaussian. With
// c = bc.label_clip, a = clamp(a_expert, -c, c), u = atanh(a), s = exp(clip(log_std)):
//   NLL(a | obs) = sum_j [ (u_j - mean_j)^2 / (2 s_j^2) + log s_j + log(2 pi) / 2 + log(1 - a_j^2) ],
// i.e. -log N(u; mean, s) plus the tanh Jacobian log(1 - a^2) (constant in the parameters; kept so
// the reported NLL is the density of the action itself), summed over action dimensions and averaged
// over the batch. Adam as torch.optim.Adam (bias-corrected, eps added to the corrected sqrt), with
// decoupled weight decay (AdamW) as DroQ's.
//
// Determinism: the only randomness is the initialization, from one torch CPU generator seeded with
// `seed` (kept in the state for what may draw from it later): same seed + same batches ->
// bit-identical parameters on CPU with the same thread count. CPU only.
// Construction sets torch::set_num_threads(config.threads) (process-wide, idempotent).
// Not thread-safe: one student per learner thread.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/messages.h"
#include "common/status.h"
#include "learner/bc_config.h"
#include "learner/replay.h"

namespace pianola::learner {

// What one batch showed, before the update's step: nll as above (nats per sample, summed over
// action dims), action_mse the mean over batch and action dims of (tanh(mean) - a)^2 with a the
// clamped expert label, log_std_mean the mean of the clipped log_std head.
struct BcStats {
  float nll = 0, action_mse = 0, log_std_mean = 0;
};

class BcStudent {
 public:
  // config validated, obs_dim and act_dim > 0 (PIANOLA_CHECK).
  BcStudent(const BcConfig& config, int obs_dim, int act_dim, uint64_t seed);
  ~BcStudent();
  BcStudent(const BcStudent&) = delete;
  BcStudent& operator=(const BcStudent&) = delete;

  // One Adam step on the batch's NLL. batch.action holds the expert's labels; reward, next_obs and
  // not_done are not read. Sizes must match (PIANOLA_CHECK).
  BcStats update(const Batch& batch);
  // The same numbers without a step (held-out data, tests). Changes nothing.
  BcStats evaluate(const Batch& batch) const;
  uint64_t updates() const;

  // The network under policy::kArchitecture's names, with actor.log_std_bounds = [bc.log_std_min,
  // bc.log_std_max].
  std::vector<Tensor> policy_tensors() const;

  // Everything needed to continue exactly: the network (policy names, no bounds tensor), for every
  // parameter P "P.adam.exp_avg" and "P.adam.exp_avg_sq", the config as "bc.*" metadata and
  // "bc_state.format" (1), "bc_state.obs_dim", "bc_state.act_dim", "bc_state.updates",
  // "bc_state.adam_step", "bc_state.rng" (the torch CPU generator's state bytes as lowercase hex).
  Archive save_state() const;
  // Restores save_state(). bc.hidden, bc.layers and the sizes must match this student's (other bc.*
  // values are informational: this student's config stays in force); errors name the missing or
  // mis-shaped key or tensor. Extra tensors and metadata are ignored. On error nothing changes.
  Status load_state(const Archive& archive);

  // tanh(mean(obs)) in libtorch (tests compare the Eigen policy with it). Sizes PIANOLA_CHECKed.
  void mean_action(std::span<const float> obs, std::span<float> action) const;

  const BcConfig& config() const;
  int obs_dim() const;
  int act_dim() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::learner
