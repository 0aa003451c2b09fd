// The DroQ actor network evaluated with Eigen, so actors and evaluators need no libtorch.
//
// Architecture kArchitecture: obs -> 3 x (Linear 256 + GELU (exact, erf)) -> two heads, Linear
// mean and Linear log_std (clipped to [-20, 2]); action = tanh(mean + exp(log_std) * eps) when
// sampling, tanh(mean) when deterministic. Tensor names and shapes (row-major [out, in]):
//   actor.fc0.weight [256, obs]  actor.fc0.bias [256]
//   actor.fc1.weight [256, 256]  actor.fc1.bias [256]
//   actor.fc2.weight [256, 256]  actor.fc2.bias [256]
//   actor.mean.weight [act, 256] actor.mean.bias [act]
//   actor.log_std.weight [act, 256] actor.log_std.bias [act]
// (hidden width and depth come from the shapes). The learner exports exactly these.
// Not thread-safe (it keeps work buffers); one per actor thread.
#pragma once

#include <memory>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola::policy {

inline constexpr const char* kArchitecture = "droq-mlp-gelu-tanh-gaussian";

class MlpPolicy {
 public:
  // Validates names, shapes and finiteness; errors name the tensor and what is wrong.
  static Result<MlpPolicy> from_tensors(const std::vector<Tensor>& tensors, const std::string& architecture);

  MlpPolicy(MlpPolicy&&) noexcept;
  MlpPolicy& operator=(MlpPolicy&&) noexcept;
  ~MlpPolicy();

  int observation_dim() const;
  int action_dim() const;

  // tanh(mean(obs)).
  void mean_action(std::span<const float> obs, std::span<float> action);
  // tanh(mean + std * N(0, 1)), noise from `rng`.
  void sample_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action);

 private:
  struct Impl;
  explicit MlpPolicy(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::policy
