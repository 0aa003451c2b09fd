// The formulas of one DroQ update (droq.h's header comment), as pure functions of torch tensors, so
// that tests can check them on hand-written numbers. Internal to the learner: droq.cpp (which
// calls them in DroqAgent::update) and tests/learner/droq_losses_test.cpp include it; droq.h
// stays free of libtorch. Shapes: B is the batch size, C the number of critics; every [B, 1] is a
// column, every [B, C] holds one critic per column, alpha is [1] (or a scalar tensor).
#pragma once

#include <torch/types.h>

namespace pianola::learner {

// The critics' regression target, [B, 1]:
//   y = reward + discount * not_done * (min_i next_q_i - alpha * next_log_pi)
// next_q is [B, C] (the target critics on (s', a'), a' ~ pi(s')), next_log_pi [B, 1] = log pi(a'|s').
// A terminal row (not_done 0) has y = reward. Call it without autograd (a target is a constant).
torch::Tensor critic_target(const torch::Tensor& reward, const torch::Tensor& not_done, const torch::Tensor& next_q,
                            const torch::Tensor& next_log_pi, const torch::Tensor& alpha, double discount);

// mean_{i, b} (q[b, i] - y[b])^2: q [B, C] (every online critic on (s, a)), y [B, 1]. A scalar.
torch::Tensor critic_loss(const torch::Tensor& q, const torch::Tensor& y);

// mean_b (alpha * log_pi[b] - mean_i q[b, i]): log_pi [B, 1] of a ~ pi(s), q [B, C] the critics on
// (s, a). A scalar; minimizing it raises Q and entropy.
torch::Tensor actor_loss(const torch::Tensor& log_pi, const torch::Tensor& q, const torch::Tensor& alpha);

// alpha * (entropy - target_entropy) with entropy = -mean_b log_pi[b]; log_pi [B, 1]. A [1] tensor.
// With alpha = exp(log_alpha) its derivative with respect to log_alpha is the loss itself (update()
// uses that), negative when the entropy is below the target: gradient descent then raises alpha.
torch::Tensor temperature_loss(const torch::Tensor& alpha, const torch::Tensor& log_pi, double target_entropy);

// Polyak averaging in place: target <- (1 - tau) * target + tau * online (same shapes; no autograd).
void polyak(torch::Tensor& target, const torch::Tensor& online, double tau);

}  // namespace pianola::learner
