// The actors' Eigen policy (no libtorch) against the learner's libtorch actor on the same weights,
// at the reference sizes, after some training so the weights are not just their initialization.
#include <chrono>
#include <random>

#include <gtest/gtest.h>

#include "common/policy/policy.h"
#include "learner/droq.h"

namespace pianola::learner {
namespace {

TEST(PolicyMatch, EigenPolicyMatchesTheLearnersNetworkOnTheSameWeights) {
  DroqConfig c;  // reference sizes: 256 x 3, obs 1144, action 39
  c.batch_size = 32;
  DroqAgent agent(c, kObservationDim, kActionDim, 5);
  std::mt19937_64 rng(9);
  std::normal_distribution<float> n(0.0f, 1.0f);
  Batch b;
  b.size = c.batch_size, b.obs_dim = kObservationDim, b.act_dim = kActionDim;
  for (int u = 0; u < 20; ++u) {
    b.obs.resize(static_cast<size_t>(b.size * kObservationDim));
    b.next_obs.resize(b.obs.size());
    b.action.resize(static_cast<size_t>(b.size * kActionDim));
    b.reward.assign(static_cast<size_t>(b.size), 0.5f);
    b.not_done.assign(static_cast<size_t>(b.size), 1.0f);
    for (auto& x : b.obs) x = n(rng);
    for (auto& x : b.next_obs) x = n(rng);
    for (auto& x : b.action) x = std::tanh(n(rng));
    (void)agent.update(b);
  }
  auto policy = policy::MlpPolicy::from_tensors(agent.policy_tensors(), policy::kArchitecture);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  ASSERT_EQ(policy->observation_dim(), kObservationDim);
  ASSERT_EQ(policy->action_dim(), kActionDim);
  std::vector<float> obs(kObservationDim), eigen(kActionDim), torch(kActionDim);
  double worst = 0, eigen_s = 0;
  for (int i = 0; i < 50; ++i) {
    for (auto& x : obs) x = n(rng);
    const auto t0 = std::chrono::steady_clock::now();
    policy->mean_action(obs, eigen);
    eigen_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    agent.act(obs, /*deterministic=*/true, torch);
    for (int k = 0; k < kActionDim; ++k) worst = std::max(worst, static_cast<double>(std::abs(eigen[k] - torch[k])));
  }
  // Both compute in float32 with different summation orders (Eigen vs OpenBLAS): a few ulps of
  // the 256-term dot products, well under 1e-5 after tanh.
  EXPECT_LT(worst, 1e-5);
  std::printf("eigen mean_action: %.1f us per call (actors' budget 200 us); worst |diff| %.2e\n", 1e6 * eigen_s / 50,
              worst);
}

}  // namespace
}  // namespace pianola::learner
