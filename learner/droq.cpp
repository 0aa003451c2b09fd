// DroQ in libtorch. Networks are written functionally (addmm, layer_norm, gelu) over parameters
// that live in one flat tensor per network family (actor, critics, target critics, temperature):
// each parameter is a view of its family's flat tensor, so Adam and the Polyak update are a handful
// of whole-buffer ops instead of a few per parameter, and the checkpoint layout is explicit.
#include "learner/droq.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <malloc.h>
#include <numbers>
#include <string>
#include <utility>

#include "learner/state_text.h"
#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include <torch/autograd.h>
#include <torch/cuda.h>
#include <torch/types.h>
#include <torch/utils.h>

#include "common/policy/policy.h"
#include "learner/droq_losses.h"

namespace pianola::learner {
namespace {

using torch::Tensor;

constexpr double kLayerNormEps = 1e-6;  // flax.linen.LayerNorm's default
constexpr const char* kStatePrefix = "droq_state.";

// Parameters of one network family in one flat float tensor; each parameter is a view of it.
struct ParamSet {
  std::vector<std::string> names;
  std::vector<std::vector<int64_t>> shapes;
  std::vector<int64_t> offsets, numels;
  int64_t numel = 0;
  Tensor flat;                // [numel]
  std::vector<Tensor> views;  // shaped views of flat; leaves with requires_grad when trainable

  int add(std::string name, std::vector<int64_t> shape) {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    names.push_back(std::move(name));
    shapes.push_back(std::move(shape));
    offsets.push_back(numel);
    numels.push_back(n);
    numel += n;
    return static_cast<int>(names.size()) - 1;
  }
  Tensor slice(const Tensor& buffer, size_t i) const { return buffer.narrow(0, offsets[i], numels[i]).view(shapes[i]); }
  // (Re)creates the views of `flat`.
  void make_views(bool trainable) {
    views.clear();
    for (size_t i = 0; i < names.size(); ++i) {
      Tensor v = slice(flat, i);
      if (trainable) v.requires_grad_(true);
      views.push_back(v);
    }
  }
  std::vector<Tensor> detached() const {
    std::vector<Tensor> out;
    out.reserve(views.size());
    for (const Tensor& v : views) out.push_back(v.detach());
    return out;
  }
};

// torch.optim.Adam's arithmetic on a flat parameter buffer, with decoupled weight decay, in one
// pass over the buffers (the ATen form, eight whole-buffer ops plus two for Polyak, is memory-bound
// and cost ~6 % of an update). Optionally folds the Polyak update of a target buffer into the same
// pass: target <- (1 - tau) target + tau p, with p the updated parameter.
struct Adam {
  Tensor exp_avg, exp_avg_sq;
  int64_t step = 0;

  void init(const ParamSet& p) {
    exp_avg = torch::zeros_like(p.flat);
    exp_avg_sq = torch::zeros_like(p.flat);
    step = 0;
  }
  void apply(Tensor& flat, const Tensor& grad, const DroqConfig& c, double weight_decay, Tensor* target = nullptr,
             double tau = 0) {
    if (!flat.is_cpu()) return apply_aten(flat, grad, c, weight_decay, target, tau);
    PIANOLA_CHECK(flat.is_contiguous() && grad.is_contiguous() && grad.numel() == flat.numel(),
                  "Adam: flat buffers expected");
    ++step;
    const double bias_correction1 = 1.0 - std::pow(c.adam_beta1, static_cast<double>(step));
    const double bias_correction2 = 1.0 - std::pow(c.adam_beta2, static_cast<double>(step));
    const Coefficients k{static_cast<float>(1.0 - c.lr * weight_decay),
                         static_cast<float>(c.adam_beta1),
                         static_cast<float>(1.0 - c.adam_beta1),
                         static_cast<float>(c.adam_beta2),
                         static_cast<float>(1.0 - c.adam_beta2),
                         static_cast<float>(1.0 / std::sqrt(bias_correction2)),
                         static_cast<float>(c.adam_eps),
                         static_cast<float>(-c.lr / bias_correction1),
                         static_cast<float>(1.0 - tau),
                         static_cast<float>(tau)};
    float* p = flat.data_ptr<float>();
    const float* g = grad.data_ptr<float>();
    float* m = exp_avg.data_ptr<float>();
    float* v = exp_avg_sq.data_ptr<float>();
    float* t = target != nullptr ? target->data_ptr<float>() : nullptr;
    at::parallel_for(0, flat.numel(), 1 << 15, [&](int64_t begin, int64_t end) {
      int64_t i = begin;
#if defined(__SSE2__)
      // 4 lanes with SSE (x86-64's baseline): -O2 does not vectorize a loop with sqrt (errno).
      for (; i + 4 <= end; i += 4) lanes4(k, p + i, g + i, m + i, v + i, t ? t + i : nullptr);
#endif
      for (; i < end; ++i) lane(k, p + i, g + i, m + i, v + i, t ? t + i : nullptr);
    });
  }
  // The ATen form of apply() (not on the CPU).
  void apply_aten(Tensor& flat, const Tensor& grad, const DroqConfig& c, double weight_decay, Tensor* target,
                  double tau) {
    torch::NoGradGuard no_grad;
    ++step;
    if (weight_decay > 0) flat.mul_(1.0 - c.lr * weight_decay);
    exp_avg.mul_(c.adam_beta1).add_(grad, 1.0 - c.adam_beta1);
    exp_avg_sq.mul_(c.adam_beta2).addcmul_(grad, grad, 1.0 - c.adam_beta2);
    const double bias_correction1 = 1.0 - std::pow(c.adam_beta1, static_cast<double>(step));
    const double bias_correction2 = 1.0 - std::pow(c.adam_beta2, static_cast<double>(step));
    const Tensor denom = exp_avg_sq.sqrt().div_(std::sqrt(bias_correction2)).add_(c.adam_eps);
    flat.addcdiv_(exp_avg, denom, -c.lr / bias_correction1);
    if (target != nullptr) polyak(*target, flat, tau);
  }

 private:
  struct Coefficients {
    float decay, beta1, one_minus_beta1, beta2, one_minus_beta2, inv_sqrt_bc2, eps, step_size, keep, tau;
  };
  static void lane(const Coefficients& k, float* p, const float* g, float* m, float* v, float* t) {
    const float mj = *m * k.beta1 + k.one_minus_beta1 * *g;
    const float vj = *v * k.beta2 + k.one_minus_beta2 * *g * *g;
    *m = mj;
    *v = vj;
    *p = *p * k.decay + k.step_size * (mj / (std::sqrt(vj) * k.inv_sqrt_bc2 + k.eps));
    if (t != nullptr) *t = *t * k.keep + k.tau * *p;
  }
#if defined(__SSE2__)
  static void lanes4(const Coefficients& k, float* p, const float* g, float* m, float* v, float* t) {
    const __m128 gj = _mm_loadu_ps(g);
    const __m128 mj =
        _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(m), _mm_set1_ps(k.beta1)), _mm_mul_ps(_mm_set1_ps(k.one_minus_beta1), gj));
    const __m128 vj = _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(v), _mm_set1_ps(k.beta2)),
                                 _mm_mul_ps(_mm_mul_ps(_mm_set1_ps(k.one_minus_beta2), gj), gj));
    _mm_storeu_ps(m, mj);
    _mm_storeu_ps(v, vj);
    const __m128 denom = _mm_add_ps(_mm_mul_ps(_mm_sqrt_ps(vj), _mm_set1_ps(k.inv_sqrt_bc2)), _mm_set1_ps(k.eps));
    const __m128 pj = _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(p), _mm_set1_ps(k.decay)),
                                 _mm_mul_ps(_mm_set1_ps(k.step_size), _mm_div_ps(mj, denom)));
    _mm_storeu_ps(p, pj);
    if (t != nullptr)
      _mm_storeu_ps(t,
                    _mm_add_ps(_mm_mul_ps(_mm_loadu_ps(t), _mm_set1_ps(k.keep)), _mm_mul_ps(_mm_set1_ps(k.tau), pj)));
  }
#endif
};

// Indices of one critic's parameters inside its ParamSet.
struct CriticIndex {
  std::vector<int> fc_w, fc_b, ln_w, ln_b;
  int out_w = -1, out_b = -1;
};

// Indices of the actor's parameters.
struct ActorIndex {
  std::vector<int> fc_w, fc_b;
  int mean_w = -1, mean_b = -1, log_std_w = -1, log_std_b = -1;
};

Tensor flat_grad(const Tensor& loss, const std::vector<Tensor>& params) {
  std::vector<Tensor> grads = torch::autograd::grad({loss}, params);
  for (Tensor& g : grads) g = g.reshape({-1});
  return torch::cat(grads);
}

}  // namespace

struct DroqAgent::Impl {
  DroqConfig config;
  int obs_dim = 0, act_dim = 0;
  torch::Device device = torch::kCPU;
  at::Generator gen;
  ParamSet actor, critic, target, temperature;
  ActorIndex actor_index;
  std::vector<CriticIndex> critic_index;  // same indices in `critic` and `target`
  Adam actor_adam, critic_adam, temperature_adam;
  uint64_t updates = 0;
  double target_entropy = 0;

  torch::TensorOptions cpu_float() const { return torch::TensorOptions().dtype(torch::kFloat32); }

  // ---- construction ----------------------------------------------------------------------

  void build_layout() {
    const int64_t h = config.hidden, o = obs_dim, a = act_dim;
    int64_t in = o;
    for (int l = 0; l < config.layers; ++l) {
      actor_index.fc_w.push_back(actor.add("actor.fc" + std::to_string(l) + ".weight", {h, in}));
      actor_index.fc_b.push_back(actor.add("actor.fc" + std::to_string(l) + ".bias", {h}));
      in = h;
    }
    actor_index.mean_w = actor.add("actor.mean.weight", {a, h});
    actor_index.mean_b = actor.add("actor.mean.bias", {a});
    actor_index.log_std_w = actor.add("actor.log_std.weight", {a, h});
    actor_index.log_std_b = actor.add("actor.log_std.bias", {a});

    for (ParamSet* set : {&critic, &target}) {
      ParamSet& ps = *set;
      const std::string family = set == &critic ? "critic" : "target_critic";
      for (int i = 0; i < config.num_critics; ++i) {
        CriticIndex ci;
        const std::string p = family + std::to_string(i);
        in = o + a;
        for (int l = 0; l < config.layers; ++l) {
          const std::string ls = std::to_string(l);
          ci.fc_w.push_back(ps.add(p + ".fc" + ls + ".weight", {h, in}));
          ci.fc_b.push_back(ps.add(p + ".fc" + ls + ".bias", {h}));
          if (config.layer_norm) {
            ci.ln_w.push_back(ps.add(p + ".ln" + ls + ".weight", {h}));
            ci.ln_b.push_back(ps.add(p + ".ln" + ls + ".bias", {h}));
          }
          in = h;
        }
        ci.out_w = ps.add(p + ".out.weight", {1, h});
        ci.out_b = ps.add(p + ".out.bias", {1});
        if (set == &critic) critic_index.push_back(ci);
      }
    }
    temperature.add("log_alpha", {1});
  }

  // Xavier-uniform weights (bound sqrt(6 / (fan_in + fan_out))), zero biases, LayerNorm scale 1.
  void init_weights(ParamSet& ps, const std::vector<int>& weights, const std::vector<int>& ones) {
    torch::NoGradGuard no_grad;
    for (int i : weights) {
      const auto& s = ps.shapes[static_cast<size_t>(i)];
      const double bound = std::sqrt(6.0 / static_cast<double>(s[0] + s[1]));
      ps.slice(ps.flat, static_cast<size_t>(i)).uniform_(-bound, bound, gen);
    }
    for (int i : ones) ps.slice(ps.flat, static_cast<size_t>(i)).fill_(1.0);
  }

  void initialize(uint64_t seed) {
    gen = at::make_generator<at::CPUGeneratorImpl>(seed);
    build_layout();
    actor.flat = torch::zeros({actor.numel}, cpu_float());
    critic.flat = torch::zeros({critic.numel}, cpu_float());
    temperature.flat = torch::full({1}, std::log(config.init_temperature), cpu_float());
    std::vector<int> actor_weights = actor_index.fc_w;
    actor_weights.push_back(actor_index.mean_w);
    actor_weights.push_back(actor_index.log_std_w);
    init_weights(actor, actor_weights, {});
    for (const CriticIndex& ci : critic_index) {
      std::vector<int> w = ci.fc_w;
      w.push_back(ci.out_w);
      init_weights(critic, w, ci.ln_w);
    }
    actor.flat = actor.flat.to(device);
    critic.flat = critic.flat.to(device);
    temperature.flat = temperature.flat.to(device);
    target.flat = critic.flat.clone();
    actor.make_views(true);
    critic.make_views(true);
    temperature.make_views(false);  // its gradient is written out in update()
    target.make_views(false);
    actor_adam.init(actor);
    critic_adam.init(critic);
    temperature_adam.init(temperature);
    target_entropy = config.target_entropy_per_action * act_dim;
  }

  // ---- randomness ------------------------------------------------------------------------

  Tensor randn(int64_t rows, int64_t cols) { return torch::randn({rows, cols}, gen, cpu_float()).to(device); }

  // Inverted dropout mask (0 with probability p, else 1 / (1 - p)). Dropped positions are drawn by
  // geometric skipping (gaps ~ Geometric(p)) from the generator's 64-bit stream: the same
  // distribution as a Bernoulli draw per element, at the cost of ~p x n draws instead of n
  // (bernoulli_ costs ~0.45 ms per 256 x 256 mask on CPU, and an update needs 18 of them).
  Tensor dropout_mask(int64_t rows, int64_t cols) {
    const double p = config.dropout;
    Tensor mask = torch::full({rows, cols}, 1.0 / (1.0 - p), cpu_float());
    float* m = mask.data_ptr<float>();
    const int64_t n = rows * cols;
    const double log_keep = std::log1p(-p);
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      auto* g = gen.get<at::CPUGeneratorImpl>();
      int64_t i = -1;
      while (true) {
        const double u = (static_cast<double>(g->random64() >> 11) + 1.0) * 0x1p-53;  // (0, 1]
        const double gap = std::floor(std::log(u) / log_keep);                        // kept before the next drop
        if (gap >= static_cast<double>(n - i)) break;
        i += static_cast<int64_t>(gap) + 1;
        if (i >= n) break;
        m[i] = 0.0f;
      }
    }
    return mask.to(device);
  }

  Tensor dropout(const Tensor& x) {
    if (config.dropout <= 0) return x;
    return x * dropout_mask(x.size(0), x.size(1));
  }

  // ---- networks --------------------------------------------------------------------------

  // Critic i of `p` (parameters of `critic` or `target`, possibly detached) from the first layer's
  // pre-activation on.
  Tensor critic_from_first(const std::vector<Tensor>& p, const CriticIndex& ci, Tensor h) {
    for (int l = 0; l < config.layers; ++l) {
      const auto li = static_cast<size_t>(l);
      if (l > 0) h = torch::addmm(p[static_cast<size_t>(ci.fc_b[li])], h, p[static_cast<size_t>(ci.fc_w[li])].t());
      h = dropout(h);
      if (config.layer_norm)
        h = at::layer_norm(h, {config.hidden}, p[static_cast<size_t>(ci.ln_w[li])], p[static_cast<size_t>(ci.ln_b[li])],
                           kLayerNormEps);
      h = at::gelu(h);
    }
    return torch::addmm(p[static_cast<size_t>(ci.out_b)], h, p[static_cast<size_t>(ci.out_w)].t());  // [B, 1]
  }

  // Q of every critic on the concatenated (obs, action) input: [B, C].
  Tensor critics(const std::vector<Tensor>& p, const Tensor& obs_act) {
    std::vector<Tensor> qs;
    for (const CriticIndex& ci : critic_index) {
      Tensor h = torch::addmm(p[static_cast<size_t>(ci.fc_b[0])], obs_act, p[static_cast<size_t>(ci.fc_w[0])].t());
      qs.push_back(critic_from_first(p, ci, h));
    }
    return torch::cat(qs, 1);
  }

  // Q of every critic where only the action needs a gradient: the first layer is split into its
  // observation and action columns. [B, C].
  Tensor critics_split(const std::vector<Tensor>& p, const Tensor& obs, const Tensor& act) {
    std::vector<Tensor> qs;
    for (const CriticIndex& ci : critic_index) {
      const Tensor& w = p[static_cast<size_t>(ci.fc_w[0])];
      Tensor h = torch::addmm(p[static_cast<size_t>(ci.fc_b[0])], obs, w.narrow(1, 0, obs_dim).t());
      h = torch::addmm(h, act, w.narrow(1, obs_dim, act_dim).t());
      qs.push_back(critic_from_first(p, ci, h));
    }
    return torch::cat(qs, 1);
  }

  // The actor's mean and clipped log-std.
  std::pair<Tensor, Tensor> actor_heads(const std::vector<Tensor>& p, const Tensor& obs) {
    const ActorIndex& ai = actor_index;
    Tensor h = obs;
    for (size_t l = 0; l < ai.fc_w.size(); ++l)
      h = at::gelu(torch::addmm(p[static_cast<size_t>(ai.fc_b[l])], h, p[static_cast<size_t>(ai.fc_w[l])].t()));
    Tensor mean = torch::addmm(p[static_cast<size_t>(ai.mean_b)], h, p[static_cast<size_t>(ai.mean_w)].t());
    Tensor log_std = torch::addmm(p[static_cast<size_t>(ai.log_std_b)], h, p[static_cast<size_t>(ai.log_std_w)].t());
    return {mean, torch::clamp(log_std, config.log_std_min, config.log_std_max)};
  }

  // A tanh-squashed Gaussian sample and its log-probability [B, 1]:
  //   log pi(a) = sum_j [log N(eps_j) - log_std_j - log(1 - tanh(u_j)^2)], u = mean + std * eps,
  // with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) (stable; distrax's Tanh bijector).
  std::pair<Tensor, Tensor> sample(const Tensor& mean, const Tensor& log_std) {
    const Tensor eps = randn(mean.size(0), mean.size(1));
    const Tensor u = mean + log_std.exp() * eps;
    const Tensor action = torch::tanh(u);
    const double log_sqrt_2pi = 0.5 * std::log(2.0 * std::numbers::pi);
    const Tensor log_det = 2.0 * (std::log(2.0) - u - torch::softplus(-2.0 * u));
    const Tensor log_prob = (-0.5 * eps * eps - log_std - log_det).sum(1, true) - log_sqrt_2pi * act_dim;
    return {action, log_prob};
  }

  Tensor as_tensor(const std::vector<float>& v, int64_t rows, int64_t cols) const {
    PIANOLA_CHECK(v.size() == static_cast<size_t>(rows * cols), "batch array has the wrong size");
    // from_blob does not copy; the batch outlives the update and is only read.
    return torch::from_blob(const_cast<float*>(v.data()), {rows, cols}, cpu_float()).to(device);
  }

  // ---- update ----------------------------------------------------------------------------

  UpdateStats update(const Batch& b) {
    PIANOLA_CHECK(b.size > 0, "update on an empty batch");
    PIANOLA_CHECK(b.obs_dim == obs_dim && b.act_dim == act_dim, "batch sizes do not match the agent");
    const int64_t n = b.size;
    const Tensor obs = as_tensor(b.obs, n, obs_dim), next_obs = as_tensor(b.next_obs, n, obs_dim);
    const Tensor action = as_tensor(b.action, n, act_dim);
    const Tensor reward = as_tensor(b.reward, n, 1), not_done = as_tensor(b.not_done, n, 1);
    UpdateStats stats;

    const Tensor alpha = temperature.flat.detach().exp();  // [1], before this update's step
    stats.temperature = alpha.item<float>();

    // Target: y = r + discount * not_done * (min_i Q'_i(s', a') - alpha log pi(a'|s')).
    Tensor y;
    {
      torch::NoGradGuard no_grad;
      const auto [mean, log_std] = actor_heads(actor.views, next_obs);
      const auto [next_action, next_log_prob] = sample(mean, log_std);
      const Tensor next_q = critics(target.views, torch::cat({next_obs, next_action}, 1));
      y = critic_target(reward, not_done, next_q, next_log_prob, alpha, config.discount);
    }

    // Critic step.
    {
      const Tensor qs = critics(critic.views, torch::cat({obs, action}, 1));
      const Tensor loss = critic_loss(qs, y);
      const Tensor grad = flat_grad(loss, critic.views);
      // Adam with the Polyak update of the target critics folded into the same pass (polyak()'s rule).
      critic_adam.apply(critic.flat, grad, config, config.weight_decay, &target.flat, config.tau);
      torch::NoGradGuard no_grad;
      stats.critic_loss = loss.item<float>();
      stats.q_mean = qs.mean().item<float>();
    }

    // Actor step on the updated critics (their weights are not differentiated).
    Tensor pi_log_prob;
    {
      const auto [mean, log_std] = actor_heads(actor.views, obs);
      const auto [pi_action, log_prob] = sample(mean, log_std);
      const Tensor q = critics_split(critic.detached(), obs, pi_action);
      const Tensor loss = actor_loss(log_prob, q, alpha);
      const Tensor grad = flat_grad(loss, actor.views);
      actor_adam.apply(actor.flat, grad, config, config.weight_decay);
      pi_log_prob = log_prob.detach();
      stats.actor_loss = loss.item<float>();
      stats.entropy = -pi_log_prob.mean().item<float>();
    }

    // Temperature step: loss alpha * (entropy - target_entropy), d/d log_alpha = the same.
    {
      torch::NoGradGuard no_grad;
      const Tensor loss = temperature_loss(alpha, pi_log_prob, target_entropy);
      temperature_adam.apply(temperature.flat, loss, config, 0.0);
      stats.temperature_loss = loss.item<float>();
    }
    ++updates;
    return stats;
  }

  // ---- state -----------------------------------------------------------------------------

  static Tensor to_cpu(const Tensor& t) { return t.detach().to(torch::kCPU).contiguous(); }

  static pianola::Tensor export_tensor(const std::string& name, const std::vector<int64_t>& shape, const Tensor& t) {
    pianola::Tensor out;
    out.name = name;
    for (int64_t d : shape) out.shape.push_back(static_cast<uint32_t>(d));
    const Tensor c = to_cpu(t);
    out.values.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
    return out;
  }

  static void export_set(const ParamSet& ps, const Adam* adam, std::vector<pianola::Tensor>& out) {
    for (size_t i = 0; i < ps.names.size(); ++i) {
      out.push_back(export_tensor(ps.names[i], ps.shapes[i], ps.slice(ps.flat, i)));
      if (adam != nullptr) {
        out.push_back(export_tensor(ps.names[i] + ".adam.exp_avg", ps.shapes[i], ps.slice(adam->exp_avg, i)));
        out.push_back(export_tensor(ps.names[i] + ".adam.exp_avg_sq", ps.shapes[i], ps.slice(adam->exp_avg_sq, i)));
      }
    }
  }

  // The actor's parameters and its log_std clip, which travels with them (common/policy/policy.h).
  std::vector<pianola::Tensor> policy_tensors() const {
    std::vector<pianola::Tensor> out;
    export_set(actor, nullptr, out);
    out.push_back({policy::kLogStdBoundsTensor,
                   {2},
                   {static_cast<float>(config.log_std_min), static_cast<float>(config.log_std_max)}});
    return out;
  }

  Archive save_state() const {
    Archive a;
    a.metadata = config.to_key_values();
    const std::string p = kStatePrefix;
    a.metadata[p + "format"] = "1";
    a.metadata[p + "obs_dim"] = std::to_string(obs_dim);
    a.metadata[p + "act_dim"] = std::to_string(act_dim);
    a.metadata[p + "updates"] = std::to_string(updates);
    a.metadata[p + "adam_step.actor"] = std::to_string(actor_adam.step);
    a.metadata[p + "adam_step.critic"] = std::to_string(critic_adam.step);
    a.metadata[p + "adam_step.temperature"] = std::to_string(temperature_adam.step);
    const Tensor rng = gen.get_state().contiguous();
    a.metadata[p + "rng"] = to_hex(rng.data_ptr<uint8_t>(), static_cast<size_t>(rng.numel()));
    export_set(actor, &actor_adam, a.tensors);
    export_set(critic, &critic_adam, a.tensors);
    export_set(target, nullptr, a.tensors);
    export_set(temperature, &temperature_adam, a.tensors);
    return a;
  }

  // Copies every tensor of `ps` (and its Adam moments) from the archive into new CPU buffers.
  static Status stage_set(const Archive& a, const ParamSet& ps, bool with_adam, std::vector<Tensor>& staged) {
    const char* suffixes[] = {"", ".adam.exp_avg", ".adam.exp_avg_sq"};
    for (int k = 0; k < (with_adam ? 3 : 1); ++k) {
      Tensor buf = torch::empty({ps.numel}, torch::TensorOptions().dtype(torch::kFloat32));
      for (size_t i = 0; i < ps.names.size(); ++i) {
        const std::string name = ps.names[i] + suffixes[k];
        const pianola::Tensor* t = a.find(name);
        if (t == nullptr) return not_found("DroQ state: tensor '" + name + "' is missing from the checkpoint");
        const std::vector<int64_t>& want = ps.shapes[i];
        bool same = t->shape.size() == want.size();
        for (size_t d = 0; same && d < want.size(); ++d) same = static_cast<int64_t>(t->shape[d]) == want[d];
        if (!same)
          return invalid_argument("DroQ state: tensor '" + name + "' has shape " + shape_string(t->shape) +
                                  ", expected " + shape_string(want) + " (a checkpoint of another architecture?)");
        if (t->values.size() != static_cast<size_t>(ps.numels[i]))
          return corrupt("DroQ state: tensor '" + name + "' has " + std::to_string(t->values.size()) +
                         " values for shape " + shape_string(want));
        std::memcpy(buf.data_ptr<float>() + ps.offsets[i], t->values.data(), sizeof(float) * t->values.size());
      }
      staged.push_back(buf);
    }
    return {};
  }

  Status load_state(const Archive& a) {
    // Architecture first: a mismatch there would otherwise surface as a confusing shape error.
    const std::map<std::string, std::string> mine = config.to_key_values();
    for (const char* key : {"droq.hidden", "droq.layers", "droq.num_critics", "droq.layer_norm"}) {
      auto v = a.get(key, "DroQ state");
      if (!v.ok()) return v.status();
      if (*v != mine.at(key))
        return invalid_argument("DroQ state: the checkpoint's architecture differs: " + std::string(key) + " is " + *v +
                                " in the checkpoint, " + mine.at(key) + " in this learner's config");
    }
    const std::string p = kStatePrefix;
    uint64_t values[7] = {};
    const char* keys[7] = {
        "format", "obs_dim", "act_dim", "updates", "adam_step.actor", "adam_step.critic", "adam_step.temperature"};
    for (int k = 0; k < 7; ++k) {
      auto v = a.get(p + keys[k], "DroQ state");
      if (!v.ok()) return v.status();
      if (!parse_u64(*v, values[k]))
        return corrupt("DroQ state: metadata '" + p + keys[k] + "' = '" + *v + "' is not a whole number");
    }
    if (values[0] != 1)
      return invalid_argument("DroQ state: format " + std::to_string(values[0]) +
                              " is not supported (this build reads 1)");
    if (values[1] != static_cast<uint64_t>(obs_dim) || values[2] != static_cast<uint64_t>(act_dim))
      return invalid_argument("DroQ state: the checkpoint's architecture differs: observation/action sizes " +
                              std::to_string(values[1]) + "/" + std::to_string(values[2]) + " in the checkpoint, " +
                              std::to_string(obs_dim) + "/" + std::to_string(act_dim) + " here");
    auto rng_hex = a.get(p + "rng", "DroQ state");
    if (!rng_hex.ok()) return rng_hex.status();
    std::vector<uint8_t> rng_bytes;
    if (!from_hex(*rng_hex, rng_bytes)) return corrupt("DroQ state: metadata '" + p + "rng' is not lowercase hex");

    std::vector<Tensor> sa, sc, st, sl;
    PIANOLA_RETURN_IF_ERROR(stage_set(a, actor, true, sa));
    PIANOLA_RETURN_IF_ERROR(stage_set(a, critic, true, sc));
    PIANOLA_RETURN_IF_ERROR(stage_set(a, target, false, st));
    PIANOLA_RETURN_IF_ERROR(stage_set(a, temperature, true, sl));

    // The generator validates the state's size and contents; try it on a scratch generator.
    const Tensor rng_state = torch::from_blob(rng_bytes.data(), {static_cast<int64_t>(rng_bytes.size())},
                                              torch::TensorOptions().dtype(torch::kUInt8))
                                 .clone();
    at::Generator restored = at::make_generator<at::CPUGeneratorImpl>(0);
    try {
      restored.set_state(rng_state);
    } catch (const c10::Error& e) {
      return corrupt("DroQ state: metadata '" + p + "rng' is not a valid generator state (" +
                     std::to_string(rng_bytes.size()) + " bytes): " + e.what_without_backtrace());
    }

    // Commit.
    torch::NoGradGuard no_grad;
    actor.flat.copy_(sa[0]);
    actor_adam.exp_avg.copy_(sa[1]);
    actor_adam.exp_avg_sq.copy_(sa[2]);
    critic.flat.copy_(sc[0]);
    critic_adam.exp_avg.copy_(sc[1]);
    critic_adam.exp_avg_sq.copy_(sc[2]);
    target.flat.copy_(st[0]);
    temperature.flat.copy_(sl[0]);
    temperature_adam.exp_avg.copy_(sl[1]);
    temperature_adam.exp_avg_sq.copy_(sl[2]);
    updates = values[3];
    actor_adam.step = static_cast<int64_t>(values[4]);
    critic_adam.step = static_cast<int64_t>(values[5]);
    temperature_adam.step = static_cast<int64_t>(values[6]);
    gen = restored;
    return {};
  }

  void act(std::span<const float> obs, bool deterministic, std::span<float> out) {
    PIANOLA_CHECK(obs.size() == static_cast<size_t>(obs_dim), "act: observation has the wrong size");
    PIANOLA_CHECK(out.size() == static_cast<size_t>(act_dim), "act: action has the wrong size");
    torch::NoGradGuard no_grad;
    Tensor o = torch::empty({1, obs_dim}, cpu_float());
    std::memcpy(o.data_ptr<float>(), obs.data(), sizeof(float) * obs.size());
    const auto [mean, log_std] = actor_heads(actor.views, o.to(device));
    const Tensor u = deterministic ? mean : mean + log_std.exp() * randn(1, act_dim);
    const Tensor a = to_cpu(torch::tanh(u));
    std::memcpy(out.data(), a.data_ptr<float>(), sizeof(float) * out.size());
  }

  double flops_per_update() const {
    const double bsz = config.batch_size, o = obs_dim, a = act_dim, h = config.hidden, l = config.layers,
                 c = config.num_critics;
    const double hidden_hh = (l - 1) * h * h;
    const double actor_fwd = 2 * bsz * (o * h + hidden_hh + 2 * h * a);
    const double critic_fwd = 2 * bsz * ((o + a) * h + hidden_hh + h);
    const double critic_input_grads_after_first = 2 * bsz * (hidden_hh + h);
    const double target_pass = actor_fwd + c * critic_fwd;
    const double critic_step = c * critic_fwd + c * critic_fwd + c * critic_input_grads_after_first;
    const double actor_step = actor_fwd + c * critic_fwd + c * (2 * bsz * a * h + critic_input_grads_after_first) +
                              actor_fwd + 2 * bsz * (hidden_hh + 2 * h * a);
    return target_pass + critic_step + actor_step;
  }
};

DroqAgent::DroqAgent(const DroqConfig& config, int obs_dim, int act_dim, uint64_t seed) : impl_(new Impl) {
  const Status valid = config.validate();
  PIANOLA_CHECK(valid.ok(), "DroqAgent needs a validated config");
  PIANOLA_CHECK(obs_dim > 0 && act_dim > 0, "DroqAgent needs positive observation and action sizes");
  // Process-wide, idempotent: see the header.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  torch::set_num_threads(config.threads);
  impl_->config = config;
  impl_->obs_dim = obs_dim;
  impl_->act_dim = act_dim;
  if (config.cuda && torch::cuda::is_available()) impl_->device = torch::Device(torch::kCUDA);
  impl_->initialize(seed);
}

DroqAgent::~DroqAgent() = default;

UpdateStats DroqAgent::update(const Batch& batch) { return impl_->update(batch); }
uint64_t DroqAgent::updates() const { return impl_->updates; }
std::vector<pianola::Tensor> DroqAgent::policy_tensors() const { return impl_->policy_tensors(); }
Archive DroqAgent::save_state() const { return impl_->save_state(); }
Status DroqAgent::load_state(const Archive& archive) { return impl_->load_state(archive); }
void DroqAgent::act(std::span<const float> obs, bool deterministic, std::span<float> action) {
  impl_->act(obs, deterministic, action);
}
double DroqAgent::flops_per_update() const { return impl_->flops_per_update(); }
const DroqConfig& DroqAgent::config() const { return impl_->config; }
int DroqAgent::obs_dim() const { return impl_->obs_dim; }
int DroqAgent::act_dim() const { return impl_->act_dim; }
std::string DroqAgent::device() const { return impl_->device.is_cuda() ? "cuda" : "cpu"; }

}  // namespace pianola::learner
