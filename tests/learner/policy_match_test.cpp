// The actors' Eigen policy (no libtorch) against the learner's libtorch actor on the same weights,
// at the reference sizes, after some training so the weights are not just their initialization.
#include <chrono>
#include <cmath>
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

// The RMS over draws and components of atanh(sampled) - atanh(mean) for one observation: the
// policy's exp(log_std), pooled.
template <class Sample, class Mean>
double sampled_std(const std::vector<float>& obs, int draws, Sample sample, Mean mean) {
  std::vector<float> m(kActionDim), a(kActionDim);
  mean(obs, m);
  double sum = 0;
  for (int d = 0; d < draws; ++d) {
    sample(obs, a);
    for (int k = 0; k < kActionDim; ++k) {
      const double u = std::atanh(static_cast<double>(a[k])) - std::atanh(static_cast<double>(m[k]));
      sum += u * u;
    }
  }
  return std::sqrt(sum / (draws * kActionDim));
}

// The learner's droq.log_std_min/max reach the Eigen policy with the weights: with bounds so tight
// that they decide the std (the head's raw outputs are far outside [-2.05, -2]), both networks
// sample with std in [exp(-2.05), exp(-2)] = [0.129, 0.135]; the same weights with the default
// [-20, 2] sample with a std several times that (so the test fails if the bounds are dropped).
TEST(PolicyMatch, EigenPolicySamplesWithTheLearnersLogStdBounds) {
  EXPECT_EQ(DroqConfig{}.log_std_min, policy::kDefaultLogStdMin);
  EXPECT_EQ(DroqConfig{}.log_std_max, policy::kDefaultLogStdMax);
  DroqConfig c;
  c.batch_size = 32;
  c.log_std_min = -2.05;
  c.log_std_max = -2.0;
  DroqAgent agent(c, kObservationDim, kActionDim, 6);
  auto policy = policy::MlpPolicy::from_tensors(agent.policy_tensors(), policy::kArchitecture);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  EXPECT_EQ(policy->log_std_min(), -2.05f);
  EXPECT_EQ(policy->log_std_max(), -2.0f);
  std::mt19937_64 rng(4);
  std::normal_distribution<float> n(0.0f, 1.0f);
  std::vector<float> obs(kObservationDim);
  for (auto& x : obs) x = n(rng);
  const double eigen = sampled_std(
      obs, 400, [&](const std::vector<float>& o, std::vector<float>& a) { policy->sample_action(o, rng, a); },
      [&](const std::vector<float>& o, std::vector<float>& a) { policy->mean_action(o, a); });
  const double torch = sampled_std(
      obs, 400, [&](const std::vector<float>& o, std::vector<float>& a) { agent.act(o, false, a); },
      [&](const std::vector<float>& o, std::vector<float>& a) { agent.act(o, true, a); });
  // 15600 draws each: the RMS is within about 2% of the true std.
  for (double s : {eigen, torch}) {
    EXPECT_GT(s, 0.95 * std::exp(-2.05));
    EXPECT_LT(s, 1.05 * std::exp(-2.0));
  }
  EXPECT_NEAR(eigen, torch, 0.05 * torch);

  std::vector<Tensor> unbounded = agent.policy_tensors();
  for (Tensor& t : unbounded)
    if (t.name == policy::kLogStdBoundsTensor) t.values = {policy::kDefaultLogStdMin, policy::kDefaultLogStdMax};
  auto loose = policy::MlpPolicy::from_tensors(unbounded, policy::kArchitecture);
  ASSERT_TRUE(loose.ok()) << loose.status().message();
  const double default_std = sampled_std(
      obs, 400, [&](const std::vector<float>& o, std::vector<float>& a) { loose->sample_action(o, rng, a); },
      [&](const std::vector<float>& o, std::vector<float>& a) { loose->mean_action(o, a); });
  EXPECT_GT(default_std, 2 * eigen);
  std::printf("sampled std: eigen %.4f, libtorch %.4f (bounds [-2.05, -2]); eigen %.4f with [-20, 2]\n", eigen, torch,
              default_std);
}

}  // namespace
}  // namespace pianola::learner
