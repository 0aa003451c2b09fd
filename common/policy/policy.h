// The DroQ actor network evaluated with Eigen, so actors and evaluators need no libtorch.
//
// Architecture kArchitecture: obs -> 3 x (Linear 256 + GELU (exact, erf)) -> two heads, Linear
// mean and Linear log_std (clipped to [log_std_min, log_std_max]); action =
// tanh(mean + exp(log_std) * eps) when sampling, tanh(mean) when deterministic. Tensor names and
// shapes (row-major [out, in]):
//   actor.fc0.weight [256, obs]  actor.fc0.bias [256]
//   actor.fc1.weight [256, 256]  actor.fc1.bias [256]
//   actor.fc2.weight [256, 256]  actor.fc2.bias [256]
//   actor.mean.weight [act, 256] actor.mean.bias [act]
//   actor.log_std.weight [act, 256] actor.log_std.bias [act]
//   actor.log_std_bounds [2]     (optional: log_std_min, log_std_max; absent: -20, 2)
// (hidden width and depth come from the shapes). The learner exports exactly these.
//
// The log_std bounds travel with the weights, as a constant tensor (what PyTorch calls a buffer),
// rather than being read by each actor from the job's droq.log_std_min/max: the learner that
// trained the network with its bounds is then their only source, every loader (actors on
// PolicyWeights, `pianola eval` and anything else on a checkpoint's "policy/" tensors) gets them
// without parsing the learner's config again on floor 1 (a second copy of droq_config's defaults
// and rules that could drift), and weights never meet a config they were not trained with. The
// tensor is optional so that weights and checkpoints written before it load with the defaults the
// learner had then; it is not in the registry's tensor_shapes (synthetic weights use the defaults).
// The first entry of the policy registry (common/policy/registry.h), which is how actors and
// evaluators load it. Not thread-safe (it keeps work buffers); one per actor thread.
#pragma once

#include <memory>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/policy/interface.h"
#include "common/status.h"

namespace pianola::policy {

inline constexpr const char* kArchitecture = "droq-mlp-gelu-tanh-gaussian";
inline constexpr const char* kLogStdBoundsTensor = "actor.log_std_bounds";
inline constexpr float kDefaultLogStdMin = -20.0f, kDefaultLogStdMax = 2.0f;  // droq_config's defaults

class MlpPolicy final : public Policy {
 public:
  // Validates names, shapes and finiteness; errors (invalid_argument) name the tensor and what is
  // wrong. Tensors outside "actor." (e.g. critics in a full checkpoint) are ignored; an unknown
  // "actor." tensor is an error. `architecture` must be kArchitecture. Copies the weights.
  static Result<MlpPolicy> from_tensors(const std::vector<Tensor>& tensors, const std::string& architecture);

  MlpPolicy(MlpPolicy&&) noexcept;
  MlpPolicy& operator=(MlpPolicy&&) noexcept;
  ~MlpPolicy() override;

  int observation_dim() const override;
  int action_dim() const override;
  // The clip of the log_std head (kLogStdBoundsTensor, or the defaults).
  float log_std_min() const;
  float log_std_max() const;

  // mean_action (Policy): tanh(mean(obs)). Does not allocate; ~30 us for 1144 -> 256x3 -> 39 on one
  // core.
  // sample_action (Policy): tanh(mean + exp(clip(log_std)) * eps), eps[i] drawn in order
  // i = 0..action_dim-1 from a std::normal_distribution<float>(0, 1) constructed per call, so the
  // result depends only on the weights, obs and the state of `rng` (action_dim normal draws).

 private:
  struct Impl;
  explicit MlpPolicy(std::unique_ptr<Impl> impl);
  void do_mean_action(std::span<const float> obs, std::span<float> action) override;
  void do_sample_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) override;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::policy
