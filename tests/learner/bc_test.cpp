// The DAgger student (learner/bc.h, registry entry "bc"): its config table, its NLL and first Adam
// step against a hand computation on a tiny network with set weights, learning a fixed synthetic
// expert, its exported tensors in the actors' Eigen MlpPolicy, and save/load continuing bit for bit.
#include "learner/bc.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/policy/policy.h"
#include "common/policy/registry.h"
#include "learner/bc_algorithm.h"
#include "learner/bc_config.h"
#include "learner/registry.h"

namespace pianola::learner {
namespace {

using KeyValues = std::map<std::string, std::string>;

std::string bc_error(const KeyValues& kv) {
  auto r = BcConfig::from_key_values(kv);
  if (r.ok()) return "";
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  return r.status().message();
}

// A batch of `obs` rows and expert `labels` (the other fields sized, zero: BC does not read them).
Batch make_batch(const std::vector<float>& obs, const std::vector<float>& labels, int obs_dim, int act_dim) {
  Batch b;
  b.size = static_cast<int>(obs.size()) / obs_dim;
  b.obs_dim = obs_dim;
  b.act_dim = act_dim;
  b.obs = obs;
  b.action = labels;
  b.next_obs.assign(obs.size(), 0.f);
  b.reward.assign(static_cast<size_t>(b.size), 0.f);
  b.not_done.assign(static_cast<size_t>(b.size), 1.f);
  return b;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0);
}

void expect_same_state(const Archive& a, const Archive& b) {
  EXPECT_EQ(a.metadata, b.metadata);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (size_t i = 0; i < a.tensors.size(); ++i) {
    EXPECT_EQ(a.tensors[i].name, b.tensors[i].name);
    EXPECT_EQ(a.tensors[i].shape, b.tensors[i].shape) << a.tensors[i].name;
    EXPECT_TRUE(same_bits(a.tensors[i].values, b.tensors[i].values)) << a.tensors[i].name << " differs";
  }
}

// ---- config ------------------------------------------------------------------------------------

// The documented defaults (bc_config.h, README), pinned as text.
const KeyValues kBcDefaults = {
    {"bc.adam_beta1", "0.9"},
    {"bc.adam_beta2", "0.999"},
    {"bc.adam_eps", "1e-08"},
    {"bc.batch_size", "256"},
    {"bc.hidden", "256"},
    {"bc.label_clip", "0.999"},
    {"bc.layers", "3"},
    {"bc.log_std_max", "2"},
    {"bc.log_std_min", "-5"},
    {"bc.lr", "3e-04"},
    {"bc.replay_capacity", "500000"},
    {"bc.threads", "1"},
    {"bc.updates_per_step", "0.5"},
    {"bc.warmup_steps", "2750"},
    {"bc.weight_decay", "0"},
};

TEST(BcConfig, DefaultsAreDocumentedAndReadBack) {
  EXPECT_EQ(BcConfig().to_key_values(), kBcDefaults);
  // A checkpoint's whole metadata: other prefixes are ignored.
  KeyValues kv = kBcDefaults;
  kv.insert({{"droq.hidden", "64"}, {"job_id", "j1"}, {"bc.updates_per_step", "2"}});
  kv["bc.updates_per_step"] = "2";
  auto c = BcConfig::from_key_values(kv);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->updates_per_step, 2.0);
  EXPECT_EQ(c->hidden, 256);
}

TEST(BcConfig, ABadValueIsRefusedNamingTheKey) {
  EXPECT_EQ(bc_error({{"bc.label_clip", "1"}}),
            "bc.label_clip = 1 is out of range: expected a finite decimal number in (0, 1)");
  EXPECT_EQ(bc_error({{"bc.label_clip", "0"}}),
            "bc.label_clip = 0 is out of range: expected a finite decimal number in (0, 1)");
  EXPECT_EQ(bc_error({{"bc.label_clip", "0.99"}}), "");
  EXPECT_EQ(bc_error({{"bc.batch_size", "0"}}),
            "bc.batch_size = 0 is out of range: expected a whole number in [1, 65536]");
  EXPECT_EQ(bc_error({{"bc.replay_capacity", "1e12"}}),
            "config key 'bc.replay_capacity' = '1e12': expected a whole number in [1, 100000000]");
  EXPECT_EQ(bc_error({{"bc.lr", "nan"}}), "config key 'bc.lr' = 'nan': expected a finite decimal number > 0");
  EXPECT_EQ(bc_error({{"bc.updates_per_step", "0"}}),
            "bc.updates_per_step = 0 is out of range: expected a finite decimal number > 0");
  EXPECT_EQ(bc_error({{"bc.log_std_min", "2"}}),
            "bc.log_std_max = 2 is out of range: expected more than bc.log_std_min (2)");
  const std::string unknown = bc_error({{"bc.hiden", "64"}});
  EXPECT_NE(unknown.find("unknown config key 'bc.hiden' (did you mean 'bc.hidden'?"), std::string::npos) << unknown;
  // Through the registry, as the learner service builds it.
  auto bad = make_algorithm({{kAlgorithmKey, "bc"}, {"bc.warmup_steps", "-1"}}, {4, 2}, 1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("bc.warmup_steps"), std::string::npos) << bad.status().message();
}

TEST(BcConfig, DataNeedsComeFromTheConfig) {
  auto a = make_algorithm({{kAlgorithmKey, "bc"}, {"bc.batch_size", "64"}, {"bc.hidden", "8"}}, {4, 2}, 1);
  ASSERT_TRUE(a.ok()) << a.status().message();
  const DataNeeds n = (*a)->data_needs();
  EXPECT_EQ(n.source, DataNeeds::Source::kReplayTransitions);
  EXPECT_EQ(n.batch_size, 64);
  EXPECT_EQ(n.updates_per_step, 0.5);
  EXPECT_EQ(n.warmup_steps, 2750);
  EXPECT_EQ(n.replay_capacity, 500000);
  EXPECT_EQ((*a)->effective_config().at("bc.hidden"), "8");
  EXPECT_EQ((*a)->device(), "cpu");
}

// ---- the NLL by hand ---------------------------------------------------------------------------

// A tiny student (obs 2 -> 1 x (Linear 2 + GELU) -> 2 actions) with set weights, computed in double.
struct Tiny {
  static constexpr int kObs = 2, kHidden = 2, kAct = 2;
  // fc0 [2, 2], fc0 bias [2], mean [2, 2], mean bias [2], log_std [2, 2], log_std bias [2].
  std::vector<double> w0 = {0.7, -0.4, 0.2, 0.9}, b0 = {0.1, -0.3};
  std::vector<double> wm = {0.5, -1.2, 0.8, 0.3}, bm = {0.05, -0.1};
  // The second log_std unit's bias 3 puts it above bc.log_std_max = 2 for these inputs (clipped).
  std::vector<double> wl = {0.3, -0.2, 0.1, 0.4}, bl = {-0.6, 3.0};

  static double gelu(double x) { return 0.5 * x * (1.0 + std::erf(x / std::numbers::sqrt2)); }

  // NLL of one (obs, label) pair, and the heads, by bc.h's formula.
  double nll(const double* obs, const double* label, double clip, double lo, double hi, double* mean_out = nullptr,
             double* log_std_out = nullptr) const {
    double h[kHidden];
    for (int i = 0; i < kHidden; ++i) h[i] = gelu(w0[2 * i] * obs[0] + w0[2 * i + 1] * obs[1] + b0[i]);
    double total = 0;
    for (int j = 0; j < kAct; ++j) {
      const double mean = wm[2 * j] * h[0] + wm[2 * j + 1] * h[1] + bm[j];
      const double log_std = std::clamp(wl[2 * j] * h[0] + wl[2 * j + 1] * h[1] + bl[j], lo, hi);
      const double a = std::clamp(label[j], -clip, clip);
      const double u = std::atanh(a), s = std::exp(log_std);
      // -log N(u; mean, s) + log(1 - a^2)
      total +=
          (u - mean) * (u - mean) / (2 * s * s) + log_std + 0.5 * std::log(2 * std::numbers::pi) + std::log(1 - a * a);
      if (mean_out) mean_out[j] = mean;
      if (log_std_out) log_std_out[j] = log_std;
    }
    return total;
  }

  std::vector<double>& param(const std::string& name) {
    std::vector<double>* p = find(name);
    PIANOLA_CHECK(p != nullptr, "not a parameter of Tiny");
    return *p;
  }
  std::vector<double>* find(const std::string& name) {
    if (name == "actor.fc0.weight") return &w0;
    if (name == "actor.fc0.bias") return &b0;
    if (name == "actor.mean.weight") return &wm;
    if (name == "actor.mean.bias") return &bm;
    if (name == "actor.log_std.weight") return &wl;
    if (name == "actor.log_std.bias") return &bl;
    return nullptr;
  }
};

constexpr float kLabelClip = 0.999f;  // bc.label_clip's default
const std::vector<float> kTinyObs = {0.5f, -1.0f, -0.8f, 0.3f};
// The second sample's first label is exactly 1: clamped to 0.999 before atanh.
const std::vector<float> kTinyLabels = {0.3f, -0.6f, 1.0f, 0.2f};

BcConfig tiny_config() {
  BcConfig c;
  c.hidden = Tiny::kHidden;
  c.layers = 1;
  c.lr = 1e-3;
  return c;
}

// The tiny student with Tiny's weights, set through its own state (save, overwrite, load).
std::unique_ptr<BcStudent> tiny_student(Tiny& t) {
  auto s = std::make_unique<BcStudent>(tiny_config(), Tiny::kObs, Tiny::kAct, 3);
  Archive a = s->save_state();
  int set = 0;
  for (pianola::Tensor& x : a.tensors) {
    if (std::vector<double>* p = t.find(x.name)) {
      EXPECT_EQ(x.values.size(), p->size()) << x.name;
      for (size_t i = 0; i < p->size(); ++i) x.values[i] = static_cast<float>((*p)[i]);
      ++set;
    }
  }
  EXPECT_EQ(set, 6);
  const Status st = s->load_state(a);
  EXPECT_TRUE(st.ok()) << st.message();
  return s;
}

// The batch's NLL, MSE and mean log_std by hand in double, on the float32 inputs and weights.
BcStats hand_stats(const Tiny& t) {
  double nll = 0, mse = 0, log_std_sum = 0;
  for (int i = 0; i < 2; ++i) {
    const double obs[2] = {kTinyObs[2 * i], kTinyObs[2 * i + 1]};
    const double label[2] = {kTinyLabels[2 * i], kTinyLabels[2 * i + 1]};
    double mean[2], log_std[2];
    nll += t.nll(obs, label, kLabelClip, -5, 2, mean, log_std);
    for (int j = 0; j < 2; ++j) {
      const double a = std::clamp(label[j], -static_cast<double>(kLabelClip), static_cast<double>(kLabelClip));
      mse += (std::tanh(mean[j]) - a) * (std::tanh(mean[j]) - a);
      log_std_sum += log_std[j];
    }
  }
  return {static_cast<float>(nll / 2), static_cast<float>(mse / 4), static_cast<float>(log_std_sum / 4)};
}

// Tiny's weights as float32 (what the student holds), back in double.
Tiny rounded(Tiny t) {
  for (auto* p : {&t.w0, &t.b0, &t.wm, &t.bm, &t.wl, &t.bl})
    for (double& v : *p) v = static_cast<float>(v);
  return t;
}

TEST(BcLoss, NllOfATinyNetworkMatchesTheHandComputation) {
  Tiny t = rounded(Tiny{});
  auto student = tiny_student(t);
  const BcStats want = hand_stats(t);
  const BcStats got = student->evaluate(make_batch(kTinyObs, kTinyLabels, Tiny::kObs, Tiny::kAct));
  // The hand value, for the record: with the Jacobian the density is of the action in (-1, 1).
  std::printf("tiny NLL: libtorch %.7f, hand %.7f; mse %.7f / %.7f; log_std mean %.7f / %.7f\n", got.nll, want.nll,
              got.action_mse, want.action_mse, got.log_std_mean, want.log_std_mean);
  EXPECT_NEAR(got.nll, want.nll, 1e-6 * std::abs(want.nll) + 1e-5);
  // The same numbers worked out separately (python3 math on the float32-rounded weights): NLL
  // 12.3441558 nats per sample, of which the Jacobian term is -3.3982705 and the log_std terms 1.5008464.
  EXPECT_NEAR(want.nll, 12.3441558, 1e-5);
  EXPECT_NEAR(want.action_mse, 0.5204384, 1e-6);
  EXPECT_NEAR(want.log_std_mean, 0.7504232, 1e-6);
  EXPECT_NEAR(got.action_mse, want.action_mse, 1e-6);
  EXPECT_NEAR(got.log_std_mean, want.log_std_mean, 1e-6);
  // The clip took effect (the second unit's raw log_std is about 3 for both samples).
  double log_std[2];
  const double obs[2] = {kTinyObs[0], kTinyObs[1]}, label[2] = {kTinyLabels[0], kTinyLabels[1]};
  (void)t.nll(obs, label, kLabelClip, -5, 2, nullptr, log_std);
  EXPECT_EQ(log_std[1], 2.0);
  // evaluate changes nothing.
  EXPECT_EQ(student->updates(), 0u);
}

// The first Adam step moves every parameter by -lr * g / (|g| + eps): -lr * sign(g) where the
// gradient is not tiny, 0 where it is 0. The gradient's sign comes from central differences of the
// hand NLL; the log_std row of the clipped unit gets no gradient and does not move.
TEST(BcLoss, FirstAdamStepDescendsTheHandGradient) {
  const Tiny t = rounded(Tiny{});
  Tiny copy = t;
  auto student = tiny_student(copy);
  const BcStats before = student->update(make_batch(kTinyObs, kTinyLabels, Tiny::kObs, Tiny::kAct));
  EXPECT_NEAR(before.nll, hand_stats(t).nll, 1e-6 * std::abs(hand_stats(t).nll) + 1e-5);
  EXPECT_EQ(student->updates(), 1u);
  const double lr = tiny_config().lr;
  const Archive after = student->save_state();
  Tiny start = t;
  int moved = 0, still = 0;
  for (const char* name : {"actor.fc0.weight", "actor.fc0.bias", "actor.mean.weight", "actor.mean.bias",
                           "actor.log_std.weight", "actor.log_std.bias"}) {
    const pianola::Tensor* p = after.find(name);
    ASSERT_NE(p, nullptr) << name;
    for (size_t i = 0; i < p->values.size(); ++i) {
      auto batch_nll = [&](double delta) {
        Tiny d = t;
        d.param(name)[i] += delta;
        double sum = 0;
        for (int k = 0; k < 2; ++k) {
          const double obs[2] = {kTinyObs[2 * k], kTinyObs[2 * k + 1]};
          const double label[2] = {kTinyLabels[2 * k], kTinyLabels[2 * k + 1]};
          sum += d.nll(obs, label, kLabelClip, -5, 2);
        }
        return sum / 2;
      };
      const double h = 1e-6, g = (batch_nll(h) - batch_nll(-h)) / (2 * h);
      const double step = p->values[i] - start.param(name)[i];
      if (std::abs(g) < 1e-9) {
        EXPECT_EQ(step, 0.0) << name << "[" << i << "] has no gradient but moved";
        ++still;
      } else if (std::abs(g) > 1e-4) {
        EXPECT_NEAR(step, -lr * (g > 0 ? 1 : -1), 1e-6) << name << "[" << i << "] g = " << g;
        ++moved;
      }
    }
  }
  // log_std.weight row 1 (2 entries) and log_std.bias[1]: clipped, no gradient; the other 15 of the
  // 18 parameters moved by one signed step.
  EXPECT_EQ(still, 3);
  EXPECT_EQ(moved, 15);
}

// ---- learning ----------------------------------------------------------------------------------

// A fixed synthetic expert: a = tanh(W obs) on low-dimensional standard-normal observations.
struct Expert {
  int obs_dim, act_dim;
  std::vector<float> w;  // [act, obs]
  Expert(int o, int a, std::mt19937_64& rng) : obs_dim(o), act_dim(a) {
    std::normal_distribution<float> n(0.f, 1.5f / std::sqrt(static_cast<float>(o)));
    for (int i = 0; i < o * a; ++i) w.push_back(n(rng));
  }
  Batch batch(int size, std::mt19937_64& rng) const {
    std::normal_distribution<float> n(0.f, 1.f);
    std::vector<float> obs, labels;
    for (int i = 0; i < size; ++i) {
      const size_t row = obs.size();
      for (int k = 0; k < obs_dim; ++k) obs.push_back(n(rng));
      for (int j = 0; j < act_dim; ++j) {
        float z = 0;
        for (int k = 0; k < obs_dim; ++k) z += w[static_cast<size_t>(j * obs_dim + k)] * obs[row + k];
        labels.push_back(std::tanh(z));
      }
    }
    return make_batch(obs, labels, obs_dim, act_dim);
  }
};

TEST(BcLearning, StudentFitsAFixedExpertOnHeldOutObservations) {
  std::mt19937_64 rng(21);
  const Expert expert(8, 3, rng);
  BcConfig c;
  c.hidden = 64;
  c.layers = 2;
  c.batch_size = 64;
  BcStudent student(c, expert.obs_dim, expert.act_dim, 5);
  const Batch held_out = expert.batch(1024, rng);
  const BcStats untrained = student.evaluate(held_out);
  constexpr int kUpdates = 2000;
  BcStats first{}, last{};
  for (int u = 0; u < kUpdates; ++u) {
    const BcStats s = student.update(expert.batch(c.batch_size, rng));
    if (u == 0) first = s;
    last = s;
  }
  const BcStats trained = student.evaluate(held_out);
  std::printf(
      "held-out action MSE: untrained %.5f, after %d updates %.5f (ratio %.4f); NLL %.3f -> %.3f; log_std mean "
      "%.3f -> %.3f (train batch: NLL %.3f -> %.3f)\n",
      untrained.action_mse, kUpdates, trained.action_mse, trained.action_mse / untrained.action_mse, untrained.nll,
      trained.nll, untrained.log_std_mean, trained.log_std_mean, first.nll, last.nll);
  EXPECT_GT(untrained.action_mse, 0.1);
  EXPECT_LT(trained.action_mse, 0.01 * untrained.action_mse);
  EXPECT_LT(trained.nll, untrained.nll - 5.0);
  EXPECT_LT(trained.log_std_mean, untrained.log_std_mean - 1.0);  // confident where it fits
  EXPECT_EQ(student.updates(), static_cast<uint64_t>(kUpdates));
}

// ---- the exported policy in the actors' network ------------------------------------------------

TEST(BcPolicy, ExportedTensorsRunInTheEigenPolicyAsInLibtorch) {
  BcConfig c;  // reference sizes: 256 x 3, obs 1144, action 39
  c.batch_size = 32;
  BcStudent student(c, kObservationDim, kActionDim, 5);
  std::mt19937_64 rng(9);
  std::normal_distribution<float> n(0.f, 1.f);
  std::vector<float> obs(static_cast<size_t>(c.batch_size * kObservationDim)),
      labels(static_cast<size_t>(c.batch_size * kActionDim));
  double update_s = 0;
  for (int u = 0; u < 20; ++u) {
    for (auto& x : obs) x = n(rng);
    for (auto& x : labels) x = std::tanh(n(rng));
    const auto t0 = std::chrono::steady_clock::now();
    (void)student.update(make_batch(obs, labels, kObservationDim, kActionDim));
    update_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const std::vector<Tensor> tensors = student.policy_tensors();
  auto policy = policy::load_policy(policy::kArchitecture, tensors);
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  ASSERT_EQ((*policy)->observation_dim(), kObservationDim);
  ASSERT_EQ((*policy)->action_dim(), kActionDim);
  auto mlp = policy::MlpPolicy::from_tensors(tensors, policy::kArchitecture);
  ASSERT_TRUE(mlp.ok()) << mlp.status().message();
  EXPECT_EQ(mlp->log_std_min(), -5.0f);  // the student's clip travels with its weights
  EXPECT_EQ(mlp->log_std_max(), 2.0f);
  std::vector<float> o(kObservationDim), eigen(kActionDim), torch(kActionDim);
  double worst = 0;
  for (int i = 0; i < 50; ++i) {
    for (auto& x : o) x = n(rng);
    (*policy)->mean_action(o, eigen);
    student.mean_action(o, torch);
    for (int k = 0; k < kActionDim; ++k) worst = std::max(worst, static_cast<double>(std::abs(eigen[k] - torch[k])));
  }
  std::printf("student at reference sizes: %.1f ms per update (batch %d, 1 thread); Eigen vs libtorch worst %.2e\n",
              1e3 * update_s / 20, c.batch_size, worst);
  EXPECT_LT(worst, 1e-5);
}

// ---- save / load -------------------------------------------------------------------------------

TEST(BcState, SaveLoadContinuesBitForBit) {
  std::mt19937_64 rng(31);
  const Expert expert(6, 2, rng);
  BcConfig c;
  c.hidden = 16;
  c.layers = 2;
  c.batch_size = 16;
  c.weight_decay = 1e-3;  // the decay path too
  BcStudent a(c, expert.obs_dim, expert.act_dim, 1);
  BcStudent b(c, expert.obs_dim, expert.act_dim, 2);  // another seed: other weights until loaded
  for (int i = 0; i < 7; ++i) (void)a.update(expert.batch(c.batch_size, rng));
  auto decoded = decode_archive(encode_archive(a.save_state()), "bc test");
  ASSERT_TRUE(decoded.ok()) << decoded.status().message();
  const Status st = b.load_state(*decoded);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(b.updates(), 7u);
  expect_same_state(a.save_state(), b.save_state());
  for (int i = 0; i < 5; ++i) {
    const Batch next = expert.batch(c.batch_size, rng);
    const BcStats sa = a.update(next), sb = b.update(next);
    EXPECT_EQ(std::memcmp(&sa, &sb, sizeof sa), 0) << "update " << i;
  }
  expect_same_state(a.save_state(), b.save_state());
}

TEST(BcState, LoadRefusesAMismatchNamingItAndChangesNothing) {
  BcConfig c;
  c.hidden = 8;
  c.layers = 1;
  BcStudent s(c, 4, 2, 1);
  const Archive before = s.save_state();

  Archive missing = before;
  std::erase_if(missing.tensors, [](const pianola::Tensor& t) { return t.name == "actor.mean.bias.adam.exp_avg"; });
  Status st = s.load_state(missing);
  EXPECT_EQ(st.code(), ErrorCode::kNotFound);
  EXPECT_NE(st.message().find("'actor.mean.bias.adam.exp_avg'"), std::string::npos) << st.message();

  BcConfig wide = c;
  wide.hidden = 16;
  st = s.load_state(BcStudent(wide, 4, 2, 1).save_state());
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("bc.hidden is 16 in the checkpoint, 8"), std::string::npos) << st.message();

  st = s.load_state(BcStudent(c, 5, 2, 1).save_state());
  EXPECT_NE(st.message().find("observation/action sizes 5/2 in the checkpoint, 4/2 here"), std::string::npos)
      << st.message();

  Archive bad_rng = before;
  bad_rng.metadata["bc_state.rng"] = "zz";
  st = s.load_state(bad_rng);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_NE(st.message().find("bc_state.rng"), std::string::npos) << st.message();

  expect_same_state(before, s.save_state());
}

}  // namespace
}  // namespace pianola::learner
