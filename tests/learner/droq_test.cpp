#include "learner/droq.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "tests/learner/random_batch.h"

namespace pianola::learner {
namespace {

// A small agent for fast tests.
DroqConfig tiny_config() {
  DroqConfig c;
  c.hidden = 32;
  c.layers = 2;
  c.batch_size = 64;
  return c;
}

// Seeded random batches of a given shape; every 7th row is terminal.
Batch random_batch(int size, int obs_dim, int act_dim, std::mt19937_64& rng) {
  return testing::random_batch(size, obs_dim, act_dim, rng, [](int i) { return i % 7 == 0 ? 0.f : 1.f; });
}

std::vector<Batch> random_batches(int n, const DroqConfig& c, int obs_dim, int act_dim, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Batch> out;
  for (int i = 0; i < n; ++i) out.push_back(random_batch(c.batch_size, obs_dim, act_dim, rng));
  return out;
}

// Bitwise equality of archives (metadata and every tensor's name, shape and values).
void expect_same_state(const Archive& a, const Archive& b) {
  EXPECT_EQ(a.metadata, b.metadata);
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (size_t i = 0; i < a.tensors.size(); ++i) {
    EXPECT_EQ(a.tensors[i].name, b.tensors[i].name);
    EXPECT_EQ(a.tensors[i].shape, b.tensors[i].shape) << a.tensors[i].name;
    EXPECT_TRUE(a.tensors[i].values == b.tensors[i].values) << a.tensors[i].name << " differs";
  }
}

Archive round_trip(const Archive& a) {
  auto decoded = decode_archive(encode_archive(a), "droq state");
  EXPECT_TRUE(decoded.ok()) << decoded.status().message();
  return decoded.ok() ? decoded.value() : Archive{};
}

// (1) A 1-step contextual bandit: reward -||a - target(obs)||^2, discount 0. The actor's mean
// action must move to the target.
TEST(DroqAgent, LearnsContextualBandit) {
  constexpr int kObs = 6, kAct = 2;
  DroqConfig c = tiny_config();
  c.discount = 0;
  c.lr = 1e-3;
  c.init_temperature = 0.05;
  auto target = [](const float* obs, int j) { return 0.6f * std::tanh(obs[j] + 0.5f * obs[j + 2]); };
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  auto make_batch = [&](int n) {
    Batch b;
    b.size = n;
    b.obs_dim = kObs;
    b.act_dim = kAct;
    for (int i = 0; i < n; ++i) {
      float o[kObs];
      for (float& x : o) x = u(rng);
      b.obs.insert(b.obs.end(), o, o + kObs);
      b.next_obs.insert(b.next_obs.end(), o, o + kObs);
      float r = 0;
      for (int j = 0; j < kAct; ++j) {
        const float a = u(rng);  // off-policy uniform actions, as in the warm-up
        b.action.push_back(a);
        r -= (a - target(o, j)) * (a - target(o, j));
      }
      b.reward.push_back(r);
      b.not_done.push_back(1.f);
    }
    return b;
  };
  const Batch eval = make_batch(500);
  DroqAgent agent(c, kObs, kAct, 7);
  auto policy_error = [&] {
    double err = 0;
    float a[kAct];
    for (int i = 0; i < eval.size; ++i) {
      const float* o = eval.obs.data() + static_cast<size_t>(i) * kObs;
      agent.act(std::span<const float>(o, kObs), true, a);
      for (int j = 0; j < kAct; ++j) err += (a[j] - target(o, j)) * (a[j] - target(o, j));
    }
    return err / eval.size;
  };
  const double before = policy_error();
  double first_critic_loss = 0, last_critic_loss = 0;
  for (int step = 0; step < 1500; ++step) {
    const UpdateStats s = agent.update(make_batch(c.batch_size));
    ASSERT_TRUE(std::isfinite(s.critic_loss) && std::isfinite(s.actor_loss));
    if (step < 50) first_critic_loss += s.critic_loss;
    if (step >= 1450) last_critic_loss += s.critic_loss;
  }
  const double after = policy_error();
  EXPECT_EQ(agent.updates(), 1500u);
  EXPECT_LT(after, before / 5) << "policy error before " << before << ", after " << after;
  EXPECT_LT(last_critic_loss, first_critic_loss / 5)
      << "critic loss first 50 " << first_critic_loss / 50 << ", last 50 " << last_critic_loss / 50;
  std::printf("bandit: policy error %.4f -> %.4f, critic loss %.4f -> %.4f\n", before, after, first_critic_loss / 50,
              last_critic_loss / 50);
}

// (2) Same seed, same batches: bit-identical.
TEST(DroqAgent, SameSeedSameBatchesBitIdentical) {
  const DroqConfig c = tiny_config();
  const auto batches = random_batches(20, c, 40, 5, 1);
  DroqAgent a(c, 40, 5, 123), b(c, 40, 5, 123), other(c, 40, 5, 124);
  for (const Batch& batch : batches) {
    const UpdateStats sa = a.update(batch), sb = b.update(batch);
    EXPECT_EQ(sa.critic_loss, sb.critic_loss);
    EXPECT_EQ(sa.actor_loss, sb.actor_loss);
    (void)other.update(batch);
  }
  const auto ta = a.policy_tensors(), tb = b.policy_tensors(), to = other.policy_tensors();
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) EXPECT_TRUE(ta[i] == tb[i]) << ta[i].name << " differs";
  expect_same_state(a.save_state(), b.save_state());
  EXPECT_FALSE(ta[0].values == to[0].values) << "another seed gave the same weights";
}

// (3) save_state -> load_state into a fresh agent -> K more updates == the uninterrupted agent.
TEST(DroqAgent, RestoredAgentContinuesBitIdentically) {
  const DroqConfig c = tiny_config();
  const auto batches = random_batches(30, c, 40, 5, 2);
  DroqAgent uninterrupted(c, 40, 5, 9), first(c, 40, 5, 9);
  for (int i = 0; i < 15; ++i) {
    (void)uninterrupted.update(batches[static_cast<size_t>(i)]);
    (void)first.update(batches[static_cast<size_t>(i)]);
  }
  // Through the real file format, into an agent with another seed (its own init is overwritten).
  const Archive saved = round_trip(first.save_state());
  DroqAgent resumed(c, 40, 5, 777);
  const Status st = resumed.load_state(saved);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(resumed.updates(), 15u);
  for (int i = 15; i < 30; ++i) {
    const UpdateStats su = uninterrupted.update(batches[static_cast<size_t>(i)]);
    const UpdateStats sr = resumed.update(batches[static_cast<size_t>(i)]);
    EXPECT_EQ(su.critic_loss, sr.critic_loss) << "update " << i;
    EXPECT_EQ(su.temperature, sr.temperature) << "update " << i;
  }
  expect_same_state(uninterrupted.save_state(), resumed.save_state());
  // The generator state came along too: stochastic actions agree.
  std::vector<float> obs(40, 0.3f), au(5), ar(5);
  uninterrupted.act(obs, false, au);
  resumed.act(obs, false, ar);
  EXPECT_EQ(au, ar);
}

// (4) load_state refuses what does not fit, naming it, and changes nothing.
TEST(DroqAgent, LoadStateRejectsMismatches) {
  const DroqConfig c = tiny_config();
  DroqAgent source(c, 40, 5, 1);
  const Archive good = source.save_state();
  DroqAgent agent(c, 40, 5, 2);
  const auto before = agent.policy_tensors();

  Archive missing = good;
  std::erase_if(missing.tensors, [](const Tensor& t) { return t.name == "critic1.ln1.bias.adam.exp_avg_sq"; });
  Status st = agent.load_state(missing);
  EXPECT_EQ(st.code(), ErrorCode::kNotFound);
  EXPECT_NE(st.message().find("'critic1.ln1.bias.adam.exp_avg_sq' is missing"), std::string::npos) << st.message();

  Archive reshaped = good;
  for (Tensor& t : reshaped.tensors)
    if (t.name == "actor.fc1.weight") t.shape = {16, 64};
  st = agent.load_state(reshaped);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("'actor.fc1.weight' has shape [16, 64], expected [32, 32]"), std::string::npos)
      << st.message();

  DroqConfig wider = c;
  wider.hidden = 48;
  DroqAgent wide(wider, 40, 5, 3);
  st = agent.load_state(wide.save_state());
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(st.message().find("droq.hidden is 48 in the checkpoint, 32 in this learner's config"), std::string::npos)
      << st.message();

  DroqAgent other_obs(c, 41, 5, 3);
  st = agent.load_state(other_obs.save_state());
  EXPECT_NE(st.message().find("observation/action sizes 41/5 in the checkpoint, 40/5 here"), std::string::npos)
      << st.message();

  Archive no_rng = good;
  no_rng.metadata.erase("droq_state.rng");
  st = agent.load_state(no_rng);
  EXPECT_NE(st.message().find("droq_state.rng"), std::string::npos) << st.message();

  Archive bad_rng = good;
  bad_rng.metadata["droq_state.rng"] = "00ff";
  st = agent.load_state(bad_rng);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_NE(st.message().find("not a valid generator state"), std::string::npos) << st.message();

  const auto after = agent.policy_tensors();
  for (size_t i = 0; i < before.size(); ++i)
    EXPECT_TRUE(before[i] == after[i]) << "a failed load changed " << before[i].name;
  EXPECT_TRUE(agent.load_state(good).ok());
  EXPECT_TRUE(agent.policy_tensors() == source.policy_tensors());

  // The checkpoint's metadata gives back the config (droq_state.* keys are not droq.* keys).
  auto config = DroqConfig::from_key_values(good.metadata);
  ASSERT_TRUE(config.ok()) << config.status().message();
  EXPECT_EQ(config->to_key_values(), c.to_key_values());
}

// Exact-GELU MLP on the exported tensors, written out by hand: the exported layout is the network
// act() evaluates.
std::vector<float> reference_mean_action(const std::vector<Tensor>& ts, const std::vector<float>& obs) {
  auto find = [&](const std::string& name) -> const Tensor& {
    for (const Tensor& t : ts)
      if (t.name == name) return t;
    ADD_FAILURE() << "no tensor " << name;
    return ts.front();
  };
  auto linear = [&](const std::string& layer, const std::vector<float>& x) {
    const Tensor& w = find(layer + ".weight");
    const Tensor& b = find(layer + ".bias");
    std::vector<float> y(w.shape[0]);
    for (uint32_t o = 0; o < w.shape[0]; ++o) {
      double s = b.values[o];
      for (uint32_t i = 0; i < w.shape[1]; ++i) s += static_cast<double>(w.values[o * w.shape[1] + i]) * x[i];
      y[o] = static_cast<float>(s);
    }
    return y;
  };
  std::vector<float> h = obs;
  for (int l = 0;; ++l) {
    const std::string name = "actor.fc" + std::to_string(l);
    bool present = false;
    for (const Tensor& t : ts) present |= t.name == name + ".weight";
    if (!present) break;
    h = linear(name, h);
    for (float& v : h) v = static_cast<float>(0.5 * v * (1.0 + std::erf(v / std::sqrt(2.0))));
  }
  std::vector<float> a = linear("actor.mean", h);
  for (float& v : a) v = std::tanh(v);
  return a;
}

// (5) policy_tensors: exactly common/policy/policy.h's names and shapes, and the network act() runs.
TEST(DroqAgent, PolicyTensorsMatchPolicyHeader) {
  const DroqConfig c;  // 256 x 3
  DroqAgent agent(c, kObservationDim, kActionDim, 5);
  const std::vector<std::pair<std::string, std::vector<uint32_t>>> expected = {
      {"actor.fc0.weight", {256, 1144}}, {"actor.fc0.bias", {256}},        {"actor.fc1.weight", {256, 256}},
      {"actor.fc1.bias", {256}},         {"actor.fc2.weight", {256, 256}}, {"actor.fc2.bias", {256}},
      {"actor.mean.weight", {39, 256}},  {"actor.mean.bias", {39}},        {"actor.log_std.weight", {39, 256}},
      {"actor.log_std.bias", {39}},      {"actor.log_std_bounds", {2}},
  };
  const auto ts = agent.policy_tensors();
  ASSERT_EQ(ts.size(), expected.size());
  for (size_t i = 0; i < ts.size(); ++i) {
    EXPECT_EQ(ts[i].name, expected[i].first);
    EXPECT_EQ(ts[i].shape, expected[i].second) << ts[i].name;
    size_t n = 1;
    for (uint32_t d : ts[i].shape) n *= d;
    EXPECT_EQ(ts[i].values.size(), n) << ts[i].name;
  }
  // Xavier-uniform weights, zero biases; the config's log_std clip.
  EXPECT_EQ(ts[1].values, std::vector<float>(256, 0.0f));
  EXPECT_EQ(ts.back().values, (std::vector<float>{-20.0f, 2.0f}));
  const float bound = std::sqrt(6.0f / (256 + 1144));
  for (float v : ts[0].values) ASSERT_LE(std::abs(v), bound);

  EXPECT_EQ(agent.device(), "cpu");
  const double flops = agent.flops_per_update();
  EXPECT_GT(flops, 2.7e9);
  EXPECT_LT(flops, 3.2e9);

  // A few updates so the weights are not the symmetric init, then compare act() with the export.
  DroqAgent small(tiny_config(), 12, 3, 8);
  for (const Batch& b : random_batches(5, tiny_config(), 12, 3, 4)) (void)small.update(b);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int k = 0; k < 5; ++k) {
    std::vector<float> obs(12), a(3);
    for (float& x : obs) x = u(rng);
    small.act(obs, true, a);
    const std::vector<float> ref = reference_mean_action(small.policy_tensors(), obs);
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(a[static_cast<size_t>(j)], ref[static_cast<size_t>(j)], 1e-5);
  }
}

// (6) The temperature falls while the entropy is above its target, and rises while below.
TEST(DroqAgent, TemperatureFollowsEntropyTarget) {
  for (const double per_action : {-5.0, 5.0}) {
    DroqConfig c = tiny_config();
    c.target_entropy_per_action = per_action;  // far below / above the initial policy's entropy
    DroqAgent agent(c, 20, 4, 11);
    const auto batches = random_batches(10, c, 20, 4, 6);
    float previous = agent.update(batches[0]).temperature;
    EXPECT_FLOAT_EQ(previous, 1.0f);  // init_temperature
    for (size_t i = 1; i < batches.size(); ++i) {
      const UpdateStats s = agent.update(batches[i]);
      if (per_action < 0) {
        EXPECT_GT(s.entropy, per_action * 4);
        EXPECT_LT(s.temperature, previous) << "update " << i;
      } else {
        EXPECT_LT(s.entropy, per_action * 4);
        EXPECT_GT(s.temperature, previous) << "update " << i;
      }
      previous = s.temperature;
    }
  }
}

// (7) Config as key-values.
TEST(DroqConfig, KeyValuesRoundTripAndRejection) {
  DroqConfig c;
  c.hidden = 128;
  c.dropout = 0.05;
  c.layer_norm = false;
  c.lr = 1e-4;
  c.weight_decay = 1e-6;
  c.discount = 0.8;
  c.replay_capacity = 100000000;
  c.threads = 2;
  auto kv = c.to_key_values();
  EXPECT_EQ(kv.at("droq.hidden"), "128");
  EXPECT_EQ(kv.at("droq.layer_norm"), "false");
  EXPECT_EQ(kv.at("droq.discount"), "0.8");
  EXPECT_EQ(kv.size(), 22u);
  kv["learner.something"] = "ignored";
  auto back = DroqConfig::from_key_values(kv);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->to_key_values(), c.to_key_values());
  EXPECT_EQ(back->replay_capacity, 100000000);
  EXPECT_EQ(back->lr, 1e-4);

  // Defaults for absent keys.
  auto defaults = DroqConfig::from_key_values({});
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults->to_key_values(), DroqConfig().to_key_values());

  auto expect_error = [](std::map<std::string, std::string> bad, const std::string& needle) {
    auto r = DroqConfig::from_key_values(bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  };
  expect_error({{"droq.hiden", "256"}}, "unknown config key 'droq.hiden'");
  expect_error({{"droq.hidden", "12x"}}, "'droq.hidden' = '12x': expected a whole number");
  expect_error({{"droq.hidden", ""}}, "'droq.hidden' = ''");
  expect_error({{"droq.layer_norm", "yes"}}, "'droq.layer_norm' = 'yes': expected true or false");
  expect_error({{"droq.lr", "nan"}}, "'droq.lr' = 'nan': expected a finite decimal number");
  expect_error({{"droq.lr", " 0.1"}}, "'droq.lr' = ' 0.1'");
  expect_error({{"droq.lr", "1e999"}}, "'droq.lr' = '1e999'");
  expect_error({{"droq.dropout", "1.5"}}, "droq.dropout = 1.5 is out of range");
  expect_error({{"droq.log_std_max", "-30"}}, "droq.log_std_max");
  expect_error({{"droq.threads", "0"}}, "droq.threads");
  EXPECT_TRUE(DroqConfig().validate().ok());
}

}  // namespace
}  // namespace pianola::learner
