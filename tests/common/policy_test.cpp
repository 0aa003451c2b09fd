// MlpPolicy against an independent double-precision reference written with plain loops, GELU
// values from Python's math.erf, validation errors, sampling, a timing print, and the policy
// registry (every entry built from synthetic tensors, run, and given broken ones).
#include "common/policy/policy.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <utility>

#include <gtest/gtest.h>

#include "common/policy/registry.h"

// Counts heap allocations, so the test can check that a forward pass allocates nothing. Eigen
// allocates with malloc (not operator new), so malloc itself is interposed (glibc exports the
// __libc_* entry points for exactly this); operator new goes through it too. Not under ASan, which
// interposes malloc itself.
#if defined(__SANITIZE_ADDRESS__)
#define PIANOLA_COUNT_MALLOC 0
#else
#define PIANOLA_COUNT_MALLOC 1
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(size_t n);
void* __libc_calloc(size_t n, size_t size);
void* __libc_realloc(void* p, size_t n);
void __libc_free(void* p);
void* malloc(size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
}
#endif

namespace pianola::policy {
namespace {

struct Shape {
  int obs, hidden, depth, act;
};

// Random weights scaled like torch's default Linear init (U(-1/sqrt(in), 1/sqrt(in))) times
// `gain`, so pre-activations are O(1) and both GELU's curved part and tanh's linear part are used.
std::vector<Tensor> random_tensors(const Shape& s, std::mt19937_64& rng, float gain = 1.7f,
                                   float log_std_bias = -1.0f) {
  std::vector<Tensor> out;
  auto linear = [&](const std::string& name, int out_dim, int in_dim, float bias_offset) {
    std::uniform_real_distribution<float> u(-gain / std::sqrt(static_cast<float>(in_dim)),
                                            gain / std::sqrt(static_cast<float>(in_dim)));
    Tensor w{name + ".weight", {static_cast<uint32_t>(out_dim), static_cast<uint32_t>(in_dim)}, {}};
    for (int i = 0; i < out_dim * in_dim; ++i) w.values.push_back(u(rng));
    Tensor b{name + ".bias", {static_cast<uint32_t>(out_dim)}, {}};
    for (int i = 0; i < out_dim; ++i) b.values.push_back(u(rng) + bias_offset);
    out.push_back(std::move(w));
    out.push_back(std::move(b));
  };
  int in = s.obs;
  for (int i = 0; i < s.depth; ++i) {
    linear("actor.fc" + std::to_string(i), s.hidden, in, 0.0f);
    in = s.hidden;
  }
  linear("actor.mean", s.act, in, 0.0f);
  linear("actor.log_std", s.act, in, log_std_bias);
  return out;
}

const Tensor& get(const std::vector<Tensor>& ts, const std::string& name) {
  for (const Tensor& t : ts) {
    if (t.name == name) return t;
  }
  ADD_FAILURE() << "no tensor " << name;
  return ts.front();
}

Tensor& mutable_get(std::vector<Tensor>& ts, const std::string& name) {
  for (Tensor& t : ts) {
    if (t.name == name) return t;
  }
  ADD_FAILURE() << name;
  return ts.front();
}

// The reference: the same network in double precision, written independently with plain loops.
struct Reference {
  std::vector<double> mean, log_std;  // log_std already clipped to [-20, 2]
};

Reference reference(const std::vector<Tensor>& ts, const std::vector<float>& obs) {
  auto linear = [&](const std::string& name, const std::vector<double>& x) {
    const Tensor& w = get(ts, name + ".weight");
    const Tensor& b = get(ts, name + ".bias");
    const size_t rows = w.shape[0], cols = w.shape[1];
    std::vector<double> y(rows);
    for (size_t r = 0; r < rows; ++r) {
      double acc = b.values[r];
      for (size_t c = 0; c < cols; ++c) acc += double{w.values[r * cols + c]} * x[c];
      y[r] = acc;
    }
    return y;
  };
  std::vector<double> h(obs.begin(), obs.end());
  for (int i = 0;; ++i) {
    const std::string name = "actor.fc" + std::to_string(i);
    bool present = false;
    for (const Tensor& t : ts) present = present || t.name == name + ".weight";
    if (!present) break;
    h = linear(name, h);
    for (double& v : h) v = 0.5 * v * (1.0 + std::erf(v / std::sqrt(2.0)));
  }
  Reference r{linear("actor.mean", h), linear("actor.log_std", h)};
  for (double& v : r.log_std) v = std::min(2.0, std::max(-20.0, v));
  return r;
}

std::vector<float> random_obs(int n, std::mt19937_64& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> obs(static_cast<size_t>(n));
  for (float& v : obs) v = g(rng);
  return obs;
}

MlpPolicy make(const std::vector<Tensor>& ts) {
  Result<MlpPolicy> p = MlpPolicy::from_tensors(ts, kArchitecture);
  if (!p.ok()) {
    ADD_FAILURE() << p.status().message();
    std::abort();
  }
  return std::move(p).value();
}

const Shape kProduction{1144, 256, 3, 39};

// ------------------------------------------------------------------------------------------------

TEST(MlpPolicy, GeluIsTheExactErfFormNotTheTanhApproximation) {
  // One unit per layer, weights 1, biases 0: action = tanh(gelu(gelu(gelu(x)))). Expected values
  // from Python's math.erf; the tanh approximation of GELU is off by ~1e-4 here.
  std::vector<Tensor> ts;
  for (const char* n : {"actor.fc0", "actor.fc1", "actor.fc2", "actor.mean", "actor.log_std"}) {
    ts.push_back({std::string(n) + ".weight", {1, 1}, {1.0f}});
    ts.push_back({std::string(n) + ".bias", {1}, {0.0f}});
  }
  MlpPolicy p = make(ts);
  const std::vector<std::pair<float, double>> cases = {{1.0f, 0.4656029972303103},
                                                       {-1.0f, -0.03273620194408949},
                                                       {0.5f, 0.12818812566060142},
                                                       {2.0f, 0.9518332424241983},
                                                       {-3.0f, -0.001007526749321637}};
  for (const auto& [x, want] : cases) {
    float a = 0;
    p.mean_action(std::span<const float>(&x, 1), std::span<float>(&a, 1));
    EXPECT_NEAR(a, want, 1e-6) << "x = " << x;
  }
}

TEST(MlpPolicy, MeanActionMatchesADoublePrecisionReference) {
  std::mt19937_64 rng(11);
  // Production size plus odd sizes (no multiple of a SIMD width) and other depths.
  for (const Shape& s : {kProduction, Shape{7, 13, 1, 3}, Shape{33, 65, 2, 5}, Shape{50, 31, 4, 1}}) {
    const std::vector<Tensor> ts = random_tensors(s, rng);
    MlpPolicy p = make(ts);
    EXPECT_EQ(p.observation_dim(), s.obs);
    EXPECT_EQ(p.action_dim(), s.act);
    double max_err = 0, max_abs = 0;
    for (int trial = 0; trial < 20; ++trial) {
      const std::vector<float> obs = random_obs(s.obs, rng);
      std::vector<float> a(static_cast<size_t>(s.act));
      p.mean_action(obs, a);
      const Reference r = reference(ts, obs);
      for (int i = 0; i < s.act; ++i) {
        const double want = std::tanh(r.mean[static_cast<size_t>(i)]);
        // float32 has a relative precision of 6e-8; a dot product of n terms accumulates about
        // sqrt(n) roundings of O(1) partial sums (sqrt(1144) ~ 34, so ~2e-6), the four layers are
        // roughly 1-Lipschitz, and tanh' <= 1. 1e-5 relative (absolute near 0) leaves margin while
        // still catching any real error (a wrong GELU or a missing bias is >1e-3).
        EXPECT_NEAR(a[static_cast<size_t>(i)], want, 1e-5 * std::max(1.0, std::abs(want)))
            << "obs " << s.obs << " output " << i;
        max_err = std::max(max_err, std::abs(a[static_cast<size_t>(i)] - want));
        max_abs = std::max(max_abs, std::abs(r.mean[static_cast<size_t>(i)]));
      }
    }
    std::printf("shape obs %d hidden %dx%d act %d: max |float - double| = %.2e (max |mean| %.2f)\n", s.obs, s.hidden,
                s.depth, s.act, max_err, max_abs);
    // The test is only meaningful if the outputs are not all saturated or all ~0.
    EXPECT_GT(max_abs, 0.1);
  }
}

TEST(MlpPolicy, ForwardPassesDoNotAllocate) {
  if (!PIANOLA_COUNT_MALLOC) GTEST_SKIP() << "malloc is not interposed under ASan";
  std::mt19937_64 rng(2);
  MlpPolicy p = make(random_tensors(kProduction, rng));
  const std::vector<float> obs = random_obs(kProduction.obs, rng);
  std::vector<float> a(static_cast<size_t>(kProduction.act));
  p.mean_action(obs, a);
#if PIANOLA_COUNT_MALLOC
  const long before = g_allocations.load();
  for (int i = 0; i < 10; ++i) {
    p.mean_action(obs, a);
    p.sample_action(obs, rng, a);
  }
  const long during = g_allocations.load() - before;
  // The counter works: constructing a policy allocates.
  const long before_make = g_allocations.load();
  MlpPolicy q = make(random_tensors({4, 4, 1, 2}, rng));
  EXPECT_GT(g_allocations.load() - before_make, 0);
  EXPECT_EQ(during, 0);
#endif
}

TEST(MlpPolicy, SamplesAreTanhOfMeanPlusClippedStdTimesNormalNoise) {
  std::mt19937_64 rng(3);
  const Shape s{20, 32, 2, 9};
  std::vector<Tensor> ts = random_tensors(s, rng);
  // log_std biases: far below, inside, and far above the clip range [-20, 2].
  std::vector<float>& ls_bias = mutable_get(ts, "actor.log_std.bias").values;
  for (size_t i = 0; i < ls_bias.size(); ++i) ls_bias[i] = std::vector<float>{-40.0f, -0.5f, 6.0f}[i % 3];
  MlpPolicy p = make(ts);
  for (int trial = 0; trial < 50; ++trial) {
    const std::vector<float> obs = random_obs(s.obs, rng);
    // The documented noise: action_dim draws of std::normal_distribution<float>(0, 1), fresh per call.
    std::mt19937_64 replay = rng;
    std::normal_distribution<float> normal(0.0f, 1.0f);
    std::vector<float> a(static_cast<size_t>(s.act));
    p.sample_action(obs, rng, a);
    const Reference r = reference(ts, obs);
    for (size_t i = 0; i < a.size(); ++i) {
      const double eps = normal(replay);
      const double want = std::tanh(r.mean[i] + std::exp(r.log_std[i]) * eps);
      EXPECT_NEAR(a[i], want, 1e-5) << "output " << i << " eps " << eps;
    }
    EXPECT_TRUE(replay == rng) << "sample_action drew a different number of values than action_dim normals";
  }
}

TEST(MlpPolicy, SamplesStayWithinTanhBoundsEvenWhenSaturated) {
  std::mt19937_64 rng(4);
  MlpPolicy p = make(random_tensors({30, 16, 2, 12}, rng, /*gain=*/8.0f, /*log_std_bias=*/50.0f));
  std::vector<float> a(12);
  bool saw_saturated = false;
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<float> obs = random_obs(30, rng);
    for (float& v : obs) v *= 100.0f;
    p.sample_action(obs, rng, a);
    for (float v : a) {
      ASSERT_TRUE(std::isfinite(v));
      ASSERT_GE(v, -1.0f);
      ASSERT_LE(v, 1.0f);
      saw_saturated = saw_saturated || std::abs(v) > 0.999f;
    }
  }
  EXPECT_TRUE(saw_saturated);
}

TEST(MlpPolicy, SamplingIsDeterministicGivenTheSeed) {
  std::mt19937_64 wrng(5);
  const std::vector<Tensor> ts = random_tensors({40, 24, 3, 6}, wrng);
  MlpPolicy p = make(ts), q = make(ts);
  const std::vector<float> obs = random_obs(40, wrng);
  std::mt19937_64 r1(99), r2(99), r3(100);
  std::vector<float> a(6), b(6), c(6);
  bool any_differs = false;
  for (int i = 0; i < 100; ++i) {
    p.sample_action(obs, r1, a);
    q.sample_action(obs, r2, b);
    p.sample_action(obs, r3, c);
    ASSERT_EQ(a, b) << "step " << i;
    any_differs = any_differs || a != c;
  }
  EXPECT_TRUE(any_differs);
}

TEST(MlpPolicy, WithVeryNegativeLogStdSamplesAverageToTheMeanAction) {
  std::mt19937_64 rng(6);
  MlpPolicy p = make(random_tensors({25, 32, 3, 8}, rng, 1.7f, /*log_std_bias=*/-30.0f));  // clipped to -20
  const std::vector<float> obs = random_obs(25, rng);
  std::vector<float> mean(8), a(8);
  p.mean_action(obs, mean);
  std::vector<double> sum(8, 0.0);
  const int n = 1000;
  for (int k = 0; k < n; ++k) {
    p.sample_action(obs, rng, a);
    for (size_t i = 0; i < 8; ++i) sum[i] += a[i];
  }
  // std = exp(-20) = 2e-9, far below float resolution around the means.
  for (size_t i = 0; i < 8; ++i) EXPECT_NEAR(sum[i] / n, mean[i], 1e-6) << i;
}

// ------------------------------------------------------------------------------------------------
// Validation

std::string load_error(const std::vector<Tensor>& ts, const std::string& arch = kArchitecture) {
  Result<MlpPolicy> p = MlpPolicy::from_tensors(ts, arch);
  if (p.ok()) return "";
  EXPECT_EQ(p.status().code(), ErrorCode::kInvalidArgument);
  return p.status().message();
}

std::vector<Tensor> small_tensors() {
  std::mt19937_64 rng(8);
  return random_tensors({10, 8, 3, 4}, rng);
}

void remove_tensor(std::vector<Tensor>& ts, const std::string& name) {
  std::erase_if(ts, [&](const Tensor& t) { return t.name == name; });
}

TEST(MlpPolicyValidation, AcceptsTheExportAndIgnoresNonActorTensors) {
  std::vector<Tensor> ts = small_tensors();
  ts.push_back({"critic.q0.fc0.weight", {3, 3}, std::vector<float>(9, std::nanf(""))});
  EXPECT_EQ(load_error(ts), "");
}

TEST(MlpPolicyValidation, WrongArchitectureNamesIt) {
  const std::string m = load_error(small_tensors(), "sac-mlp-relu");
  EXPECT_NE(m.find("'sac-mlp-relu'"), std::string::npos) << m;
  EXPECT_NE(m.find(kArchitecture), std::string::npos) << m;
}

TEST(MlpPolicyValidation, MissingTensorsAreNamed) {
  for (const std::string name : {"actor.fc0.weight", "actor.fc1.bias", "actor.mean.weight", "actor.mean.bias",
                                 "actor.log_std.weight", "actor.log_std.bias"}) {
    std::vector<Tensor> ts = small_tensors();
    remove_tensor(ts, name);
    const std::string m = load_error(ts);
    // Removing fc0.weight also makes its bias an orphan; either message names an fc0 tensor.
    const std::string want = name == "actor.fc0.weight" ? "'actor.fc0." : "'" + name + "'";
    EXPECT_NE(m.find(want), std::string::npos) << name << ": " << m;
    EXPECT_FALSE(m.empty()) << name;
  }
  std::vector<Tensor> ts = small_tensors();
  remove_tensor(ts, "actor.fc1.weight");  // a gap: fc2 is not reachable
  const std::string m = load_error(ts);
  EXPECT_NE(m.find("actor.fc"), std::string::npos) << m;
  EXPECT_FALSE(m.empty());
}

TEST(MlpPolicyValidation, WrongShapesAreNamedWithTheExpectation) {
  struct Case {
    std::string name;
    std::vector<uint32_t> shape;
    std::string want;
  };
  const std::vector<Case> cases = {
      {"actor.fc1.weight", {8, 7}, "'actor.fc1.weight': shape [8, 7], expected [out, 8]"},
      {"actor.fc0.bias", {7}, "'actor.fc0.bias': shape [7], expected [8]"},
      {"actor.mean.weight", {4, 5}, "'actor.mean.weight': shape [4, 5], expected [out, 8]"},
      {"actor.log_std.weight", {3, 8}, "'actor.log_std.weight': shape [3, 8], expected [4, 8]"},
      {"actor.fc2.weight", {64}, "'actor.fc2.weight': shape [64], expected a non-empty matrix"},
  };
  for (const Case& c : cases) {
    std::vector<Tensor> ts = small_tensors();
    Tensor& t = mutable_get(ts, c.name);
    t.shape = c.shape;
    size_t n = 1;
    for (uint32_t d : c.shape) n *= d;
    t.values.assign(n, 0.1f);
    if (c.name == "actor.log_std.weight") {
      mutable_get(ts, "actor.log_std.bias").shape = {3};
      mutable_get(ts, "actor.log_std.bias").values.assign(3, 0.0f);
    }
    const std::string m = load_error(ts);
    EXPECT_NE(m.find(c.want), std::string::npos) << m;
  }
  std::vector<Tensor> ts = small_tensors();
  mutable_get(ts, "actor.fc1.weight").values.pop_back();
  const std::string m = load_error(ts);
  EXPECT_NE(m.find("'actor.fc1.weight': has 63 values but shape [8, 8] needs 64"), std::string::npos) << m;
}

TEST(MlpPolicyValidation, NonFiniteValuesAreNamed) {
  for (const float bad : {std::nanf(""), INFINITY, -INFINITY}) {
    std::vector<Tensor> ts = small_tensors();
    mutable_get(ts, "actor.fc2.bias").values[5] = bad;
    const std::string m = load_error(ts);
    EXPECT_NE(m.find("'actor.fc2.bias': value 5 is " + std::string(std::isnan(bad) ? "NaN" : "infinite")),
              std::string::npos)
        << m;
  }
}

TEST(MlpPolicyValidation, UnknownActorTensorsAndDuplicatesAreRejected) {
  std::vector<Tensor> ts = small_tensors();
  ts.push_back({"actor.fc9.weight", {8, 8}, std::vector<float>(64, 0.0f)});
  std::string m = load_error(ts);
  EXPECT_NE(m.find("'actor.fc9.weight'"), std::string::npos) << m;

  ts = small_tensors();
  ts.push_back(ts.front());
  m = load_error(ts);
  EXPECT_NE(m.find("'actor.fc0.weight': appears twice"), std::string::npos) << m;
}

// ------------------------------------------------------------------------------------------------
// The registry: every entry built from synthetic tensors of its own shapes, run, and broken.

// Values for `shapes` scaled like torch's default Linear init (matrices U(-1/sqrt(in), 1/sqrt(in))),
// so that every architecture sees pre-activations of order 1.
std::vector<Tensor> synthetic_tensors(const std::vector<TensorShape>& shapes, std::mt19937_64& rng) {
  std::vector<Tensor> out;
  for (const TensorShape& s : shapes) {
    size_t n = 1;
    for (uint32_t d : s.shape) n *= d;
    const float scale = s.shape.size() >= 2 ? 1.0f / std::sqrt(static_cast<float>(s.shape.back())) : 0.1f;
    std::uniform_real_distribution<float> u(-scale, scale);
    Tensor t{s.name, s.shape, {}};
    t.values.reserve(n);
    for (size_t i = 0; i < n; ++i) t.values.push_back(u(rng));
    out.push_back(std::move(t));
  }
  return out;
}

bool all_finite_in_unit_box(const std::vector<float>& a) {
  return std::all_of(a.begin(), a.end(), [](float v) { return std::isfinite(v) && v >= -1.0f && v <= 1.0f; });
}

// The production dimensions and a small task, so both a wide and a narrow first layer are covered.
constexpr std::pair<int, int> kRegistryDims[] = {{1144, 39}, {7, 3}};

TEST(PolicyRegistry, NamesAreUniqueFindableAndTheDroqMlpComesFirst) {
  const std::vector<PolicyArchitecture> reg = policy_registry();
  ASSERT_FALSE(reg.empty());
  EXPECT_EQ(reg.front().name, kArchitecture);
  for (size_t i = 0; i < reg.size(); ++i) {
    EXPECT_FALSE(reg[i].summary.empty()) << reg[i].name;
    EXPECT_NE(reg[i].load, nullptr) << reg[i].name;
    EXPECT_NE(reg[i].tensor_shapes, nullptr) << reg[i].name;
    for (size_t j = i + 1; j < reg.size(); ++j) EXPECT_NE(reg[i].name, reg[j].name);
    const auto found = find_policy_architecture(reg[i].name);
    ASSERT_TRUE(found.has_value()) << reg[i].name;
    EXPECT_EQ(found->name, reg[i].name);
    EXPECT_NE(known_architectures().find(reg[i].name), std::string::npos) << known_architectures();
  }
  EXPECT_FALSE(find_policy_architecture("no-such-network").has_value());
}

TEST(PolicyRegistry, EveryEntryLoadsFromItsShapesAndActsFinitelyAndDeterministically) {
  for (const PolicyArchitecture& arch : policy_registry()) {
    for (const auto& [obs_dim, act_dim] : kRegistryDims) {
      SCOPED_TRACE(arch.name + " " + std::to_string(obs_dim) + " -> " + std::to_string(act_dim));
      std::mt19937_64 rng(21);
      const std::vector<Tensor> ts = synthetic_tensors(arch.tensor_shapes(obs_dim, act_dim), rng);
      Result<std::unique_ptr<Policy>> loaded = load_policy(arch.name, ts);
      ASSERT_TRUE(loaded.ok()) << loaded.status().message();
      Policy& p = **loaded;
      EXPECT_EQ(p.observation_dim(), obs_dim);
      EXPECT_EQ(p.action_dim(), act_dim);
      Result<std::unique_ptr<Policy>> twin = arch.load(ts);  // a second copy of the same weights
      ASSERT_TRUE(twin.ok()) << twin.status().message();

      const std::vector<float> zero(static_cast<size_t>(obs_dim), 0.0f);
      for (const std::vector<float>& obs : {zero, random_obs(obs_dim, rng)}) {
        std::vector<float> a(static_cast<size_t>(act_dim), 7.0f), b(a), c(a);
        p.mean_action(obs, a);
        p.mean_action(obs, b);
        (*twin)->mean_action(obs, c);
        EXPECT_TRUE(all_finite_in_unit_box(a));
        EXPECT_EQ(a, b) << "mean_action twice on the same observation";
        EXPECT_EQ(a, c) << "the same weights loaded twice";

        std::mt19937_64 r1(5), r2(5);
        std::vector<float> s1(a.size()), s2(a.size()), s3(a.size());
        p.sample_action(obs, r1, s1);
        (*twin)->sample_action(obs, r2, s2);
        EXPECT_TRUE(all_finite_in_unit_box(s1));
        EXPECT_EQ(s1, s2) << "sample_action with equally seeded streams";
        p.sample_action(obs, r1, s3);  // the stream moved on: a different draw
        EXPECT_NE(s1, s3);
      }
    }
  }
}

// The DroQ entry's shapes are the learner's export, and loading through the registry runs the
// network the double-precision reference computes.
TEST(PolicyRegistry, TheDroqEntryRunsTheReferenceNetwork) {
  const auto arch = find_policy_architecture(kArchitecture);
  ASSERT_TRUE(arch.has_value());
  std::mt19937_64 rng(22);
  const std::vector<Tensor> ts = synthetic_tensors(arch->tensor_shapes(1144, 39), rng);
  EXPECT_EQ(get(ts, "actor.fc0.weight").shape, (std::vector<uint32_t>{256, 1144}));
  EXPECT_EQ(get(ts, "actor.fc2.weight").shape, (std::vector<uint32_t>{256, 256}));
  EXPECT_EQ(get(ts, "actor.log_std.weight").shape, (std::vector<uint32_t>{39, 256}));
  auto p = load_policy(kArchitecture, ts);
  ASSERT_TRUE(p.ok()) << p.status().message();
  const std::vector<float> obs = random_obs(1144, rng);
  std::vector<float> a(39);
  (*p)->mean_action(obs, a);
  const Reference ref = reference(ts, obs);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], std::tanh(ref.mean[i]), 2e-5) << i;
}

std::string registry_error(const std::string& arch, const std::vector<Tensor>& ts) {
  Result<std::unique_ptr<Policy>> p = load_policy(arch, ts);
  if (p.ok()) return "";
  EXPECT_EQ(p.status().code(), ErrorCode::kInvalidArgument);
  return p.status().message();
}

// For every entry and every tensor it carries: an extra dimension, a missing value, or the tensor
// gone is an invalid_argument (not an abort); the first two name the tensor.
TEST(PolicyRegistry, EveryEntryRejectsWrongShapesWithAnErrorNamingTheTensor) {
  for (const PolicyArchitecture& arch : policy_registry()) {
    std::mt19937_64 rng(23);
    const std::vector<Tensor> good = synthetic_tensors(arch.tensor_shapes(10, 4), rng);
    ASSERT_EQ(registry_error(arch.name, good), "") << arch.name;
    for (size_t i = 0; i < good.size(); ++i) {
      const std::string& name = good[i].name;
      SCOPED_TRACE(arch.name + " " + name);
      std::vector<Tensor> ts = good;
      ts[i].shape.push_back(1);  // same values, one more dimension
      std::string m = registry_error(arch.name, ts);
      EXPECT_NE(m.find("'" + name + "'"), std::string::npos) << m;

      ts = good;
      ts[i].values.pop_back();
      m = registry_error(arch.name, ts);
      EXPECT_NE(m.find("'" + name + "'"), std::string::npos) << m;

      ts = good;
      ts.erase(ts.begin() + static_cast<std::ptrdiff_t>(i));
      EXPECT_NE(registry_error(arch.name, ts), "");
    }
  }
}

TEST(PolicyRegistry, AnUnknownArchitectureIsAnErrorNamingItAndTheKnownOnes) {
  std::mt19937_64 rng(24);
  const std::vector<Tensor> ts = synthetic_tensors(policy_registry().front().tensor_shapes(10, 4), rng);
  const std::string m = registry_error("sac-mlp-relu", ts);
  EXPECT_NE(m.find("'sac-mlp-relu'"), std::string::npos) << m;
  for (const PolicyArchitecture& arch : policy_registry()) EXPECT_NE(m.find(arch.name), std::string::npos) << m;
  EXPECT_NE(registry_error("", ts), "");
}

// ---- log_std bounds (kLogStdBoundsTensor) -------------------------------------------------------

// Obs 10 -> action 4 with a zero mean head and a log_std head that outputs `raw_log_std` whatever
// the observation, plus the bounds tensor when given.
std::vector<Tensor> head_tensors(const std::vector<float>& raw_log_std, std::optional<std::pair<float, float>> bounds) {
  std::mt19937_64 rng(31);
  std::vector<Tensor> ts = synthetic_tensors(policy_registry().front().tensor_shapes(10, 4), rng);
  for (Tensor& t : ts) {
    if (t.name == "actor.mean.weight" || t.name == "actor.mean.bias" || t.name == "actor.log_std.weight")
      std::fill(t.values.begin(), t.values.end(), 0.0f);
    if (t.name == "actor.log_std.bias") t.values = raw_log_std;
  }
  if (bounds) ts.push_back({kLogStdBoundsTensor, {2}, {bounds->first, bounds->second}});
  return ts;
}

// sample_action's action for a zero mean: tanh(exp(clip(raw, lo, hi)) * eps), eps drawn as it does.
std::vector<float> expected_sample(const std::vector<float>& raw, float lo, float hi, std::mt19937_64 rng) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> out;
  for (float r : raw) {
    const float eps = normal(rng);
    out.push_back(std::tanh(std::exp(std::clamp(r, lo, hi)) * eps));
  }
  return out;
}

TEST(MlpPolicy, SamplingClipsLogStdToTheBoundsThatCameWithTheWeights) {
  const std::vector<float> raw = {-3.0f, 0.3f, -0.3f, -2.5f};
  auto with = MlpPolicy::from_tensors(head_tensors(raw, std::make_pair(-1.0f, -0.5f)), kArchitecture);
  auto without = MlpPolicy::from_tensors(head_tensors(raw, std::nullopt), kArchitecture);
  ASSERT_TRUE(with.ok()) << with.status().message();
  ASSERT_TRUE(without.ok()) << without.status().message();
  EXPECT_EQ(with->log_std_min(), -1.0f);
  EXPECT_EQ(with->log_std_max(), -0.5f);
  EXPECT_EQ(without->log_std_min(), kDefaultLogStdMin);  // weights from before the tensor
  EXPECT_EQ(without->log_std_max(), kDefaultLogStdMax);

  const std::vector<float> obs(10, 0.3f);
  std::vector<float> a(4), b(4);
  std::mt19937_64 rng(77);
  const std::vector<float> want_with = expected_sample(raw, -1.0f, -0.5f, rng);
  const std::vector<float> want_without = expected_sample(raw, kDefaultLogStdMin, kDefaultLogStdMax, rng);
  std::mt19937_64 ra = rng, rb = rng;
  with->sample_action(obs, ra, a);
  without->sample_action(obs, rb, b);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(a[k], want_with[k], 1e-6) << k;
    EXPECT_NEAR(b[k], want_without[k], 1e-6) << k;
  }
  // Every component is clipped by [-1, -0.5] but none by [-20, 2]: all four differ.
  for (size_t k = 0; k < 4; ++k) EXPECT_GT(std::abs(a[k] - b[k]), 1e-3) << k;
  // The mean action does not depend on the bounds.
  with->mean_action(obs, a);
  without->mean_action(obs, b);
  EXPECT_EQ(a, b);
}

TEST(MlpPolicy, BadLogStdBoundsAreErrorsNamingTheTensor) {
  const std::vector<float> raw = {0, 0, 0, 0};
  const std::string name = std::string("'") + kLogStdBoundsTensor + "'";
  auto expect_refused = [&](std::vector<Tensor> ts, const std::string& needle) {
    auto p = MlpPolicy::from_tensors(ts, kArchitecture);
    ASSERT_FALSE(p.ok());
    EXPECT_EQ(p.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(p.status().message().find(name), std::string::npos) << p.status().message();
    EXPECT_NE(p.status().message().find(needle), std::string::npos) << p.status().message();
  };
  expect_refused(head_tensors(raw, std::make_pair(1.0f, -1.0f)), "is not a range");
  expect_refused(head_tensors(raw, std::make_pair(std::nanf(""), 1.0f)), "is not a range");
  std::vector<Tensor> ts = head_tensors(raw, std::make_pair(-1.0f, 1.0f));
  ts.back().shape = {1, 2};
  expect_refused(ts, "expected [2]");
  ts.back().shape = {3};
  ts.back().values.push_back(2.0f);
  expect_refused(ts, "expected [2]");
  // Equal bounds (float rounding of close config values) are a valid, constant std.
  EXPECT_TRUE(MlpPolicy::from_tensors(head_tensors(raw, std::make_pair(-1.0f, -1.0f)), kArchitecture).ok());
}

// ------------------------------------------------------------------------------------------------

TEST(MlpPolicy, TimingOfTheProductionNetwork) {
  std::mt19937_64 rng(9);
  MlpPolicy p = make(random_tensors(kProduction, rng));
  const std::vector<float> obs = random_obs(kProduction.obs, rng);
  std::vector<float> a(static_cast<size_t>(kProduction.act));
  for (int i = 0; i < 200; ++i) p.mean_action(obs, a);
  using Clock = std::chrono::steady_clock;
  const int n = 3000;
  auto t0 = Clock::now();
  for (int i = 0; i < n; ++i) p.mean_action(obs, a);
  const double mean_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / n;
  t0 = Clock::now();
  for (int i = 0; i < n; ++i) p.sample_action(obs, rng, a);
  const double sample_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / n;
  // Not an assertion: shared CI machines vary. ~0.44 M multiply-adds per call.
  std::printf("mean_action obs %d -> %dx%d -> %d: %.1f us/call; sample_action: %.1f us/call\n", kProduction.obs,
              kProduction.hidden, kProduction.depth, kProduction.act, mean_us, sample_us);
}

}  // namespace
}  // namespace pianola::policy
