// DroQ's losses and targets (droq_losses.h). The operation order is the one DroqAgent::update has
// always used: results are bit-identical to it, which the determinism tests rely on.
#include "learner/droq_losses.h"

#include <tuple>

#include <torch/utils.h>

namespace pianola::learner {

using torch::Tensor;

Tensor critic_target(const Tensor& reward, const Tensor& not_done, const Tensor& next_q, const Tensor& next_log_pi,
                     const Tensor& alpha, double discount) {
  const Tensor min_q = std::get<0>(next_q.min(1, true));
  return reward + discount * not_done * (min_q - alpha * next_log_pi);
}

Tensor critic_loss(const Tensor& q, const Tensor& y) { return (q - y).pow(2).mean(); }

Tensor actor_loss(const Tensor& log_pi, const Tensor& q, const Tensor& alpha) {
  return (alpha * log_pi - q.mean(1, true)).mean();
}

Tensor temperature_loss(const Tensor& alpha, const Tensor& log_pi, double target_entropy) {
  const Tensor entropy = -log_pi.mean();
  return alpha * (entropy - target_entropy);
}

void polyak(Tensor& target, const Tensor& online, double tau) {
  torch::NoGradGuard no_grad;
  // mul_ + add_ rather than lerp_: lerp_ is ~7x slower on CPU in libtorch 1.13.
  target.mul_(1.0 - tau).add_(online, tau);
}

}  // namespace pianola::learner
