// DroQ's target and losses (learner/droq_losses.h) on hand-written tensors, each expected value
// worked out by hand in the comment above it, and two checks through DroqAgent::update, which calls
// the same functions: the Polyak rule on the saved target critics, and a terminal batch.
#include "learner/droq_losses.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <torch/autograd.h>

#include "common/checkpoint/archive.h"
#include "learner/droq.h"
#include "tests/learner/random_batch.h"

namespace pianola::learner {
namespace {

// A float tensor from rows of values ([rows, cols]).
torch::Tensor rows(const std::vector<std::vector<float>>& values) {
  const int64_t n = static_cast<int64_t>(values.size()), m = static_cast<int64_t>(values.front().size());
  torch::Tensor t = torch::empty({n, m}, torch::kFloat32);
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < m; ++j) t[i][j] = values[static_cast<size_t>(i)][static_cast<size_t>(j)];
  return t;
}

torch::Tensor column(const std::vector<float>& values) {
  std::vector<std::vector<float>> r;
  for (float v : values) r.push_back({v});
  return rows(r);
}

torch::Tensor scalar1(float v) { return torch::full({1}, v, torch::kFloat32); }

// Every value of t (in row-major order) within 1e-6 of expected.
void expect_values(const torch::Tensor& t, const std::vector<float>& expected, const std::string& what) {
  const torch::Tensor c = t.detach().contiguous().reshape({-1});
  ASSERT_EQ(c.numel(), static_cast<int64_t>(expected.size())) << what;
  for (size_t i = 0; i < expected.size(); ++i) {
    const float got = c[static_cast<int64_t>(i)].item<float>(), want = expected[i];
    EXPECT_NEAR(got, want, 1e-6) << what << "[" << i << "]";
  }
}

// ---- critic target ---------------------------------------------------------------------------

// The bootstrap takes the smallest target critic of each row (the smaller one sits in a different
// column in different rows), not the largest or the mean. alpha * log pi is 0 here.
TEST(DroqLosses, CriticTargetTakesMinOverTargetCritics) {
  const torch::Tensor reward = column({1, 2, -1}), not_done = column({1, 1, 1});
  const torch::Tensor next_q = rows({{3, 5}, {4, 2}, {-1, 0.5f}});
  const torch::Tensor next_log_pi = column({0, 0, 0});
  // y = r + 0.5 * 1 * (min_i Q'_i - 0):
  //   row 0: 1 + 0.5 * min(3, 5)    =  1 + 1.5 =  2.5   (max: 3.5, mean: 3)
  //   row 1: 2 + 0.5 * min(4, 2)    =  2 + 1   =  3     (max: 4, mean: 3.5)
  //   row 2: -1 + 0.5 * min(-1, .5) = -1 - 0.5 = -1.5   (max: -0.75, mean: -1.125)
  const torch::Tensor y = critic_target(reward, not_done, next_q, next_log_pi, scalar1(0.5f), 0.5);
  expect_values(y, {2.5f, 3.f, -1.5f}, "y");
}

// A terminal row (not_done 0) is its reward alone: no Q, no entropy bonus.
TEST(DroqLosses, CriticTargetNotDoneMasksTheBootstrap) {
  const torch::Tensor reward = column({1, 1}), not_done = column({1, 0});
  const torch::Tensor next_q = rows({{2, 4}, {2, 4}});
  const torch::Tensor next_log_pi = column({-1, -1});
  // alpha 0.5, discount 0.5:
  //   row 0 (not done): 1 + 0.5 * 1 * (min(2, 4) - 0.5 * -1) = 1 + 0.5 * 2.5 = 2.25
  //   row 1 (terminal): 1 + 0.5 * 0 * (...)                  = 1              (unmasked: 2.25)
  const torch::Tensor y = critic_target(reward, not_done, next_q, next_log_pi, scalar1(0.5f), 0.5);
  expect_values(y, {2.25f, 1.f}, "y");
}

// The discount multiplies the whole bootstrap (soft value = Q minus alpha log pi), not Q alone.
TEST(DroqLosses, CriticTargetDiscountsTheSoftValue) {
  const torch::Tensor reward = column({1}), not_done = column({1});
  const torch::Tensor next_q = rows({{4, 6}});
  const torch::Tensor next_log_pi = column({2});
  // alpha 0.5, discount 0.25: 1 + 0.25 * (min(4, 6) - 0.5 * 2) = 1 + 0.25 * 3 = 1.75
  //   (discount 1: 4; discount on Q only: 1 + 1 - 1 = 1)
  const torch::Tensor y = critic_target(reward, not_done, next_q, next_log_pi, scalar1(0.5f), 0.25);
  expect_values(y, {1.75f}, "y");
}

// The entropy bonus enters as - alpha * log pi: an unlikely next action (log pi < 0) raises y.
TEST(DroqLosses, CriticTargetSubtractsAlphaLogPi) {
  const torch::Tensor reward = column({0, 0}), not_done = column({1, 1});
  const torch::Tensor next_q = rows({{1, 1}, {1, 1}});
  const torch::Tensor next_log_pi = column({-2, 3});
  // alpha 0.5, discount 1:
  //   row 0: 0 + (1 - 0.5 * -2) = 1 + 1   =  2     (+ alpha log pi: 0)
  //   row 1: 0 + (1 - 0.5 * 3)  = 1 - 1.5 = -0.5   (+ alpha log pi: 2.5)
  const torch::Tensor y = critic_target(reward, not_done, next_q, next_log_pi, scalar1(0.5f), 1.0);
  expect_values(y, {2.f, -0.5f}, "y");
}

// ---- critic, actor and temperature losses ----------------------------------------------------

TEST(DroqLosses, CriticLossIsMeanOverCriticsAndBatch) {
  const torch::Tensor q = rows({{1, 3}, {0, -2}});
  const torch::Tensor y = column({2, 1});
  // q - y = [[1 - 2, 3 - 2], [0 - 1, -2 - 1]] = [[-1, 1], [-1, -3]];
  // squares 1, 1, 1, 9; mean = 12 / 4 = 3   (sum: 12; mean over the batch of the sum over critics: 6)
  expect_values(critic_loss(q, y), {3.f}, "critic loss");
}

// mean_b (alpha log pi - mean_i Q_i); its gradient pushes Q up and log pi down.
TEST(DroqLosses, ActorLossIsAlphaLogPiMinusMeanQ) {
  const torch::Tensor log_pi = column({-1, 2}).requires_grad_(true);
  const torch::Tensor q = rows({{1, 3}, {4, 0}}).requires_grad_(true);
  // alpha 0.5:
  //   row 0: 0.5 * -1 - (1 + 3) / 2 = -0.5 - 2 = -2.5
  //   row 1: 0.5 * 2  - (4 + 0) / 2 =  1   - 2 = -1
  //   mean: (-2.5 - 1) / 2 = -1.75   (- alpha log pi: -2.25; min over critics: -0.25)
  const torch::Tensor loss = actor_loss(log_pi, q, scalar1(0.5f));
  expect_values(loss, {-1.75f}, "actor loss");
  // d loss / d log_pi[b] = alpha / B = 0.25; d loss / d q[b, i] = -1 / (B * C) = -0.25.
  const std::vector<torch::Tensor> grads = torch::autograd::grad({loss}, {log_pi, q});
  expect_values(grads[0], {0.25f, 0.25f}, "d actor loss / d log pi");
  expect_values(grads[1], {-0.25f, -0.25f, -0.25f, -0.25f}, "d actor loss / d Q");
}

// alpha (H - target) with H = -mean log pi, as a function of log_alpha: below the target entropy
// the gradient is negative, so a descent step raises alpha; above it, alpha falls. The gradient
// equals the loss (d exp(x) / dx = exp(x)), which update() uses instead of differentiating.
TEST(DroqLosses, TemperatureLossRaisesAlphaBelowTargetEntropy) {
  const double target_entropy = -0.5;
  struct Case {
    std::vector<float> log_pi;
    float loss;  // by hand, alpha = 0.5
    const char* what;
  };
  const Case cases[] = {
      // H = -(1 + 2) / 2 = -1.5 < -0.5: 0.5 * (-1.5 - -0.5) = 0.5 * -1 = -0.5   (flipped: +0.5)
      {{1, 2}, -0.5f, "entropy below target"},
      // H = -(-1 - 2) / 2 = 1.5 > -0.5: 0.5 * (1.5 - -0.5) = 0.5 * 2 = 1        (flipped: -1)
      {{-1, -2}, 1.f, "entropy above target"},
  };
  for (const Case& c : cases) {
    const torch::Tensor log_alpha = torch::full({1}, std::log(0.5f), torch::kFloat32).requires_grad_(true);
    const torch::Tensor loss = temperature_loss(log_alpha.exp(), column(c.log_pi), target_entropy);
    expect_values(loss, {c.loss}, std::string("temperature loss, ") + c.what);
    const torch::Tensor grad = torch::autograd::grad({loss}, {log_alpha})[0];
    expect_values(grad, {c.loss}, std::string("d temperature loss / d log_alpha, ") + c.what);
    if (c.loss < 0)
      EXPECT_LT(grad.item<float>(), 0.f) << "a descent step must raise alpha when the " << c.what;
    else
      EXPECT_GT(grad.item<float>(), 0.f) << "a descent step must lower alpha when the " << c.what;
  }
}

// ---- Polyak ---------------------------------------------------------------------------------

TEST(DroqLosses, PolyakMovesTargetTauOfTheWayToOnline) {
  torch::Tensor target = torch::tensor({1.f, 2.f, -4.f, 0.f});
  const torch::Tensor online = torch::tensor({3.f, 2.f, 0.f, 1.f});
  // tau 0.25: 0.75 * target + 0.25 * online
  //   0.75 + 0.75 = 1.5;  1.5 + 0.5 = 2;  -3 + 0 = -3;  0 + 0.25 = 0.25
  //   (swapped, 0.25 * target + 0.75 * online: 2.5, 2, -1, 0.75)
  polyak(target, online, 0.25);
  expect_values(target, {1.5f, 2.f, -3.f, 0.25f}, "target");
  expect_values(online, {3.f, 2.f, 0.f, 1.f}, "online (unchanged)");
}

// ---- through DroqAgent::update ----------------------------------------------------------------

DroqConfig small_config() {
  DroqConfig c;
  c.hidden = 16;
  c.layers = 2;
  c.batch_size = 8;
  return c;
}

Batch random_batch(int size, int obs_dim, int act_dim, float not_done, uint64_t seed) {
  std::mt19937_64 rng(seed);
  return testing::random_batch(size, obs_dim, act_dim, rng, [not_done](int) { return not_done; });
}

const Tensor& find_tensor(const Archive& a, const std::string& name) {
  static const Tensor kMissing;
  const Tensor* t = a.find(name);
  if (t == nullptr) ADD_FAILURE() << "no tensor " << name;
  return t != nullptr ? *t : kMissing;
}

// After one update, every target critic value is (1 - tau) * its old value + tau * the updated
// online critic's (the targets start as copies of the critics).
TEST(DroqLosses, AgentUpdateAveragesTargetCritics) {
  constexpr int kObs = 5, kAct = 2;
  DroqConfig c = small_config();
  c.tau = 0.25;
  DroqAgent agent(c, kObs, kAct, 3);
  const Archive before = agent.save_state();
  agent.update(random_batch(c.batch_size, kObs, kAct, 1.f, 9));
  const Archive after = agent.save_state();

  double worst = 0, moved = 0;
  std::string worst_name;
  int checked = 0;
  for (const Tensor& t : after.tensors) {
    if (t.name.rfind("target_critic", 0) != 0) continue;
    const std::string online = t.name.substr(std::string("target_").size());
    const Tensor& target0 = find_tensor(before, t.name);
    const Tensor& critic0 = find_tensor(before, online);
    const Tensor& critic1 = find_tensor(after, online);
    ASSERT_EQ(target0.values, critic0.values) << t.name << " does not start as a copy of " << online;
    for (size_t i = 0; i < t.values.size(); ++i) {
      const double want = (1 - c.tau) * target0.values[i] + c.tau * critic1.values[i];
      const double err = std::abs(t.values[i] - want);
      if (err > worst) {
        worst = err;
        worst_name = t.name + "[" + std::to_string(i) + "]";
      }
      moved = std::max(moved, std::abs(static_cast<double>(critic1.values[i]) - critic0.values[i]));
      ++checked;
    }
  }
  EXPECT_GT(checked, 0);
  EXPECT_GT(moved, 1e-5) << "the critics did not move: the check has no power";
  EXPECT_LT(worst, 1e-6) << "target != (1 - tau) target + tau critic at " << worst_name;
}

// An all-terminal batch trains the critics on y = r whatever the discount: the same state as an
// agent with discount 0 (same seed, same batch; the target's actor sample is drawn in both).
TEST(DroqLosses, AgentTerminalBatchTargetsRewardOnly) {
  constexpr int kObs = 5, kAct = 2;
  const Batch batch = random_batch(8, kObs, kAct, 0.f, 17);
  DroqConfig discounted = small_config(), myopic = small_config();
  discounted.discount = 0.9;
  myopic.discount = 0;
  DroqAgent a(discounted, kObs, kAct, 4), b(myopic, kObs, kAct, 4);
  const UpdateStats sa = a.update(batch), sb = b.update(batch);
  EXPECT_EQ(sa.critic_loss, sb.critic_loss) << "a terminal batch's critic loss depends on the discount";
  const Archive xa = a.save_state(), xb = b.save_state();
  ASSERT_EQ(xa.tensors.size(), xb.tensors.size());
  std::vector<std::string> differ;
  for (size_t i = 0; i < xa.tensors.size(); ++i)
    if (xa.tensors[i].values != xb.tensors[i].values) differ.push_back(xa.tensors[i].name);
  EXPECT_TRUE(differ.empty()) << differ.size() << " of " << xa.tensors.size() << " state tensors differ, the first "
                              << (differ.empty() ? "" : differ.front());
}

}  // namespace
}  // namespace pianola::learner
