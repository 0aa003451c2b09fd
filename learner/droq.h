// DroQ (SAC with dropout + LayerNorm Q ensembles), in libtorch, kept behind this header so that only
// droq.cpp, droq_losses.cpp (and the benchmark) include libtorch headers (compile time; STYLE.md
// point 1). The target and loss formulas below are droq_losses.h's functions (learner-internal).
//
// Networks (facts sheet §10): actor MLP hidden x layers GELU -> mean, log_std heads, tanh-squashed
// Gaussian; num_critics critics, each hidden layer Dense -> Dropout -> LayerNorm -> GELU, then
// Dense(1), input concat(obs, action); target critics by Polyak averaging; learned temperature;
// Xavier-uniform weights, zero biases. One update: critic step on
// y = r + discount * not_done * (min_i Q'_i(s', a') - alpha log pi(a'|s')), actor step on
// mean(alpha log pi - mean_i Q_i), temperature step on alpha * (-log pi - target_entropy).
// Not thread-safe: one agent per learner thread.
//
// Implementation notes (droq.cpp has the details):
// - Exact (erf) GELU everywhere, as the Eigen policy (the JAX reference uses flax's tanh
//   approximation); critic LayerNorm epsilon 1e-6 (flax's default).
// - Critic loss mean((Q_i - y)^2) over critics and batch; alpha in all three losses is the value
//   before this update's temperature step; the actor step uses the just-updated critics.
// - Adam as torch.optim.Adam (bias-corrected, eps added to sqrt of the corrected second moment);
//   weight_decay is decoupled (AdamW / optax.adamw: p -= lr * wd * p before the Adam step) and
//   applies to actor and critic parameters, not to the temperature.
// - All randomness (init, action noise, dropout masks) comes from one torch CPU generator seeded
//   with `seed`: same seed + same batches -> bit-identical results on CPU (same thread count).
//   act(..., deterministic=false) draws from it too.
// - Construction sets process-wide state: torch::set_num_threads(config.threads) and glibc's
//   mallopt(M_MMAP_THRESHOLD, 64 MiB) + mallopt(M_TRIM_THRESHOLD, 1 GiB). Both are idempotent; the
//   malloc settings stop glibc from returning and page-faulting back libtorch's many 0.2-10 MB
//   temporaries every update (platform notes: 51-73 ms -> 31-33 ms per update).

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/messages.h"
#include "common/status.h"
#include "learner/droq_config.h"
#include "learner/replay.h"

namespace pianola::learner {

// What one update saw. temperature is the alpha this update's losses used (the value before its
// temperature step); q_mean is the mean online Q over critics and batch in the critic step; entropy
// is -mean log pi(a|s) of the actor step's actions.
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

  // The actor's parameters under policy::kArchitecture's names (common/policy/policy.h).
  std::vector<Tensor> policy_tensors() const;

  // Everything needed to continue exactly: all networks, target critics, optimizer moments and
  // step counts, log temperature, update count, RNG state, and config as "droq.*" metadata.
  // Tensors: the actor under policy names ("actor.fc0.weight" ...), "critic<i>.fc<l>.weight|bias",
  // "critic<i>.ln<l>.weight|bias" (with layer_norm), "critic<i>.out.weight|bias", the same with
  // "target_critic<i>.", "log_alpha" [1], and for every trained parameter P "P.adam.exp_avg" and
  // "P.adam.exp_avg_sq" (log_alpha included). Metadata besides droq.*: "droq_state.format" (1),
  // "droq_state.obs_dim", "droq_state.act_dim", "droq_state.updates",
  // "droq_state.adam_step.actor|critic|temperature" (one step count per optimizer: all parameters
  // of an optimizer share it), and "droq_state.rng": the torch CPU generator's get_state() bytes
  // as lowercase hex (exact, and free of float bit-pattern concerns).
  Archive save_state() const;
  // Restores save_state(); errors name the missing or mis-shaped tensor, or a config mismatch.
  // The architecture (droq.hidden, droq.layers, droq.num_critics, droq.layer_norm and the obs and
  // action sizes) must match this agent's; other droq.* values are informational (this agent's
  // config stays in force). Extra tensors and metadata are ignored. On error nothing is changed.
  Status load_state(const Archive& archive);

  // libtorch inference (tests compare the Eigen policy with it). obs has obs_dim floats, action
  // act_dim (PIANOLA_CHECK). Sampling (deterministic false) advances the agent's generator.
  void act(std::span<const float> obs, bool deterministic, std::span<float> action);

  // Floating-point operations of one update counted from the matrix multiplies (forward and
  // backward), for `pianola bench learner`. What is counted (2*m*n*k per GEMM, batch B):
  //   target: actor forward on s' + every target critic forward on (s', a');
  //   critic step: every critic forward on (s, a) + backward (weight grads of every layer, input
  //     grads of every layer but the first: the input is data);
  //   actor step: actor forward on s, every critic forward on (s, pi(s)) + backward to the action
  //     only (critic weights are not differentiated; the first critic layer is split into its obs
  //     and action columns so only the action columns' input grad is computed), actor backward
  //     (weight grads, input grads of all but the first layer).
  // LayerNorm, GELU, dropout, Adam and Polyak are not counted. Reference sizes: 2.82 GFLOP.
  double flops_per_update() const;

  const DroqConfig& config() const;
  int obs_dim() const;
  int act_dim() const;
  // "cpu" or "cuda": where the networks live (cuda only when config.cuda and CUDA is available).
  std::string device() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::learner
