// Every entry of the learning-algorithm registry (STYLE.md point 3): built from the registry at its
// small sizes, trained a few updates on synthetic finite transitions, its published policy checked
// against its architecture, and its state saved and restored into a fresh instance bit for bit.
#include "learner/registry.h"

#include <cmath>
#include <cstring>
#include <functional>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/policy/policy.h"

namespace pianola::learner {
namespace {

// The job's sizes, as the learner service passes them.
const JobDims kDims{kGoalDim + kStateDim, kActionDim};
constexpr uint64_t kSeed = 7;

std::vector<std::string> registry_names() {
  std::vector<std::string> names;
  for (const auto& spec : algorithm_registry()) names.push_back(spec.name);
  return names;
}

// The entry's small config naming the entry, as a job's config would.
std::map<std::string, std::string> small_config(const std::string& name) {
  auto spec = find_algorithm(name);
  EXPECT_TRUE(spec.has_value()) << name;
  std::map<std::string, std::string> c = spec ? spec->small_config : std::map<std::string, std::string>{};
  c[kAlgorithmKey] = name;
  return c;
}

std::unique_ptr<Algorithm> make(const std::string& name, uint64_t seed) {
  auto a = make_algorithm(small_config(name), kDims, seed);
  EXPECT_TRUE(a.ok()) << name << ": " << a.status().message();
  return a.ok() ? std::move(a).value() : nullptr;
}

// Synthetic finite transitions: goal-like 0/1 half of the observation, continuous rest.
Batch synthetic_batch(int size, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Batch b;
  b.size = size;
  b.obs_dim = kDims.obs_dim;
  b.act_dim = kDims.act_dim;
  auto obs = [&](std::vector<float>& out) {
    for (int i = 0; i < size; ++i)
      for (int j = 0; j < kDims.obs_dim; ++j) out.push_back(j < kGoalDim ? (u(rng) > 0.8f ? 1.f : 0.f) : u(rng));
  };
  obs(b.obs);
  obs(b.next_obs);
  for (int i = 0; i < size * kDims.act_dim; ++i) b.action.push_back(u(rng));
  for (int i = 0; i < size; ++i) b.reward.push_back(u(rng));
  for (int i = 0; i < size; ++i) b.not_done.push_back(i % 5 == 0 ? 0.f : 1.f);
  return b;
}

bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0);
}

void expect_same_stats(const std::vector<Stat>& a, const std::vector<Stat>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(std::memcmp(&a[i].value, &b[i].value, sizeof(float)), 0)
        << a[i].name << ": " << a[i].value << " vs " << b[i].value;
  }
}

// Metadata equal and every tensor equal bit for bit (name, shape, values), in order.
void expect_same_state(const Archive& a, const Archive& b) {
  EXPECT_EQ(a.metadata, b.metadata);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (size_t i = 0; i < a.tensors.size(); ++i) {
    EXPECT_EQ(a.tensors[i].name, b.tensors[i].name);
    EXPECT_EQ(a.tensors[i].shape, b.tensors[i].shape) << a.tensors[i].name;
    EXPECT_TRUE(same_bits(a.tensors[i].values, b.tensors[i].values)) << a.tensors[i].name << " differs";
  }
}

// What each published architecture implies for its tensors. A new architecture adds its checker
// here (the test fails for an architecture without one).
using ShapeCheck = std::function<void(const PolicyTensors&, const JobDims&)>;
const std::map<std::string, ShapeCheck>& shape_checks() {
  static const std::map<std::string, ShapeCheck> checks = {
      {policy::kArchitecture,
       [](const PolicyTensors& p, const JobDims& dims) {
         // The actors' own loader validates names, the layer chain and finiteness.
         auto mlp = policy::MlpPolicy::from_tensors(p.tensors, p.architecture);
         ASSERT_TRUE(mlp.ok()) << mlp.status().message();
         EXPECT_EQ(mlp->observation_dim(), dims.obs_dim);
         EXPECT_EQ(mlp->action_dim(), dims.act_dim);
         for (const Tensor& t : p.tensors) EXPECT_EQ(t.name.rfind("actor.", 0), 0u) << t.name;
       }},
  };
  return checks;
}

void expect_valid_policy(const PolicyTensors& p, const JobDims& dims) {
  ASSERT_FALSE(p.tensors.empty());
  std::set<std::string> names;
  for (const Tensor& t : p.tensors) {
    EXPECT_TRUE(names.insert(t.name).second) << "duplicate tensor " << t.name;
    size_t n = 1;
    for (uint32_t d : t.shape) n *= d;
    EXPECT_EQ(t.values.size(), n) << t.name;
    EXPECT_TRUE(all_finite(t.values)) << t.name;
  }
  auto check = shape_checks().find(p.architecture);
  ASSERT_NE(check, shape_checks().end()) << "no shape check for architecture '" << p.architecture << "'";
  check->second(p, dims);
}

class EveryAlgorithm : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryAlgorithm, TrainsOnFiniteDataToFiniteStatsAndPublishesItsArchitecture) {
  auto algorithm = make(GetParam(), kSeed);
  ASSERT_NE(algorithm, nullptr);
  EXPECT_EQ(algorithm->name(), GetParam());
  EXPECT_FALSE(algorithm->effective_config().empty());
  const DataNeeds needs = algorithm->data_needs();
  EXPECT_EQ(needs.source, DataNeeds::Source::kReplayTransitions);
  EXPECT_LE(needs.batch_size, 16) << "the small config should make small batches";
  expect_valid_policy(algorithm->policy(), kDims);  // before any update: what actors start with
  std::mt19937_64 rng(11);
  for (int i = 0; i < 3; ++i) {
    const std::vector<Stat> stats = algorithm->update(synthetic_batch(needs.batch_size, rng));
    ASSERT_FALSE(stats.empty());
    std::set<std::string> names;
    for (const Stat& s : stats) {
      EXPECT_TRUE(names.insert(s.name).second) << "duplicate stat " << s.name;
      EXPECT_TRUE(std::isfinite(s.value)) << s.name << " = " << s.value;
    }
  }
  EXPECT_EQ(algorithm->updates(), 3u);
  expect_valid_policy(algorithm->policy(), kDims);
}

TEST_P(EveryAlgorithm, SaveThenLoadIntoAFreshInstanceIsBitIdenticalAndContinuesIdentically) {
  auto trained = make(GetParam(), kSeed);
  ASSERT_NE(trained, nullptr);
  const int batch = trained->data_needs().batch_size;
  std::mt19937_64 rng(13);
  for (int i = 0; i < 3; ++i) (void)trained->update(synthetic_batch(batch, rng));

  // Through the file format, into an instance of another seed: the state must carry everything.
  auto decoded = decode_archive(encode_archive(trained->save_state()), "registry test");
  ASSERT_TRUE(decoded.ok()) << decoded.status().message();
  EXPECT_EQ(decoded->metadata.at(kAlgorithmKey), GetParam());
  auto restored = make(GetParam(), kSeed + 1);
  ASSERT_NE(restored, nullptr);
  const Status st = restored->load_state(*decoded);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(restored->updates(), trained->updates());
  expect_same_state(trained->save_state(), restored->save_state());
  const PolicyTensors p1 = trained->policy(), p2 = restored->policy();
  EXPECT_EQ(p1.architecture, p2.architecture);
  ASSERT_EQ(p1.tensors.size(), p2.tensors.size());
  for (size_t i = 0; i < p1.tensors.size(); ++i) EXPECT_TRUE(same_bits(p1.tensors[i].values, p2.tensors[i].values));

  const Batch next = synthetic_batch(batch, rng);
  expect_same_stats(trained->update(next), restored->update(next));
  expect_same_state(trained->save_state(), restored->save_state());
}

TEST_P(EveryAlgorithm, RefusesACheckpointOfAnotherAlgorithmAndChangesNothing) {
  auto algorithm = make(GetParam(), kSeed);
  ASSERT_NE(algorithm, nullptr);
  std::mt19937_64 rng(17);
  (void)algorithm->update(synthetic_batch(algorithm->data_needs().batch_size, rng));
  const Archive before = algorithm->save_state();
  auto other = make(GetParam(), kSeed + 1);
  ASSERT_NE(other, nullptr);
  Archive foreign = other->save_state();
  foreign.metadata[kAlgorithmKey] = "not-" + GetParam();
  const Status st = algorithm->load_state(foreign);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("not-" + GetParam()), std::string::npos) << st.message();
  EXPECT_NE(st.message().find(kAlgorithmKey), std::string::npos) << st.message();
  expect_same_state(before, algorithm->save_state());
}

// Checkpoints written before there was a choice of algorithm carry no kAlgorithmKey: they load.
TEST_P(EveryAlgorithm, LoadsAnArchiveWithoutTheAlgorithmStamp) {
  auto trained = make(GetParam(), kSeed);
  ASSERT_NE(trained, nullptr);
  std::mt19937_64 rng(19);
  (void)trained->update(synthetic_batch(trained->data_needs().batch_size, rng));
  Archive unstamped = trained->save_state();
  ASSERT_EQ(unstamped.metadata.erase(kAlgorithmKey), 1u);
  auto restored = make(GetParam(), kSeed + 1);
  ASSERT_NE(restored, nullptr);
  const Status st = restored->load_state(unstamped);
  ASSERT_TRUE(st.ok()) << st.message();
  expect_same_state(trained->save_state(), restored->save_state());
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryAlgorithm, ::testing::ValuesIn(registry_names()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

TEST(AlgorithmRegistry, NamesAreUniqueAndDroqIsTheDefault) {
  const auto names = registry_names();
  ASSERT_FALSE(names.empty());
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
  EXPECT_EQ(names.front(), "droq");  // the learner as it was before there was a choice
  auto chosen = algorithm_for({{"droq.hidden", "64"}});
  ASSERT_TRUE(chosen.ok()) << chosen.status().message();
  EXPECT_EQ(chosen->name, "droq");
  for (const auto& spec : algorithm_registry()) {
    EXPECT_FALSE(spec.summary.empty()) << spec.name;
    EXPECT_TRUE(static_cast<bool>(spec.make)) << spec.name;
  }
}

TEST(AlgorithmRegistry, UnknownNameAndBadConfigAreErrorsThatSayWhat) {
  auto unknown = make_algorithm({{kAlgorithmKey, "ppo"}}, kDims, kSeed);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("'ppo'"), std::string::npos) << unknown.status().message();
  EXPECT_NE(unknown.status().message().find("droq"), std::string::npos) << unknown.status().message();
  auto bad = make_algorithm({{kAlgorithmKey, "droq"}, {"droq.hidden", "wide"}}, kDims, kSeed);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("droq.hidden"), std::string::npos) << bad.status().message();
}

}  // namespace
}  // namespace pianola::learner
