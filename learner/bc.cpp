// The DAgger student in libtorch: one policy network (policy::kArchitecture), its NLL on expert
// labels, Adam. Parameters are separate leaf tensors in the policy's order (fc0..fc{L-1}, mean,
// log_std); the student is small (0.44 M parameters at the reference sizes), so Adam is plain ATen.
#include "learner/bc.h"

#include <ATen/CPUGeneratorImpl.h>
#include <cmath>
#include <cstring>
#include <numbers>
#include <utility>

#include <torch/autograd.h>
#include <torch/types.h>
#include <torch/utils.h>

#include "common/policy/policy.h"
#include "learner/state_text.h"

namespace pianola::learner {
namespace {

using torch::Tensor;

constexpr const char* kStatePrefix = "bc_state.";
constexpr const char* kWhat = "BC state";

torch::TensorOptions cpu_float() { return torch::TensorOptions().dtype(torch::kFloat32); }

// Per-sample NLL [B] of the clamped labels under the tanh-squashed Gaussian (bc.h's formula).
Tensor nll_per_sample(const Tensor& mean, const Tensor& log_std, const Tensor& label, double label_clip) {
  const Tensor a = torch::clamp(label, -label_clip, label_clip);
  const Tensor u = torch::atanh(a);
  const Tensor z = (u - mean) * torch::exp(-log_std);
  const double log_sqrt_2pi = 0.5 * std::log(2.0 * std::numbers::pi);
  const Tensor per_dim = 0.5 * z * z + log_std + log_sqrt_2pi + torch::log1p(-a * a);
  return per_dim.sum(1);
}

}  // namespace

struct BcStudent::Impl {
  BcConfig config;
  int obs_dim = 0, act_dim = 0;
  at::Generator gen;
  std::vector<std::string> names;
  std::vector<std::vector<int64_t>> shapes;
  std::vector<Tensor> params;               // leaves with requires_grad, in `names` order
  std::vector<Tensor> exp_avg, exp_avg_sq;  // Adam moments, same order
  int64_t adam_step = 0;
  uint64_t updates = 0;

  // ---- construction ----------------------------------------------------------------------

  void add(std::string name, std::vector<int64_t> shape) {
    names.push_back(std::move(name));
    shapes.push_back(std::move(shape));
  }

  void initialize(uint64_t seed) {
    gen = at::make_generator<at::CPUGeneratorImpl>(seed);
    const int64_t h = config.hidden, a = act_dim;
    int64_t in = obs_dim;
    for (int l = 0; l < config.layers; ++l) {
      add("actor.fc" + std::to_string(l) + ".weight", {h, in});
      add("actor.fc" + std::to_string(l) + ".bias", {h});
      in = h;
    }
    add("actor.mean.weight", {a, h});
    add("actor.mean.bias", {a});
    add("actor.log_std.weight", {a, h});
    add("actor.log_std.bias", {a});
    torch::NoGradGuard no_grad;
    for (const auto& shape : shapes) {
      Tensor p = torch::zeros(shape, cpu_float());
      // Xavier-uniform weights (bound sqrt(6 / (fan_in + fan_out))), zero biases.
      if (shape.size() == 2) {
        const double bound = std::sqrt(6.0 / static_cast<double>(shape[0] + shape[1]));
        p.uniform_(-bound, bound, gen);
      }
      params.push_back(p.requires_grad_(true));
      exp_avg.push_back(torch::zeros(shape, cpu_float()));
      exp_avg_sq.push_back(torch::zeros(shape, cpu_float()));
    }
  }

  // ---- network and loss ------------------------------------------------------------------

  // The mean and clipped log_std heads, [B, act_dim] each.
  std::pair<Tensor, Tensor> heads(const Tensor& obs) const {
    Tensor h = obs;
    const auto l = static_cast<size_t>(config.layers);
    for (size_t i = 0; i < l; ++i) h = at::gelu(torch::addmm(params[2 * i + 1], h, params[2 * i].t()));
    const Tensor mean = torch::addmm(params[2 * l + 1], h, params[2 * l].t());
    const Tensor log_std = torch::addmm(params[2 * l + 3], h, params[2 * l + 2].t());
    return {mean, torch::clamp(log_std, config.log_std_min, config.log_std_max)};
  }

  Tensor as_tensor(const std::vector<float>& v, int64_t rows, int64_t cols) const {
    PIANOLA_CHECK(v.size() == static_cast<size_t>(rows * cols), "batch array has the wrong size");
    // from_blob does not copy; the batch outlives the call and is only read.
    return torch::from_blob(const_cast<float*>(v.data()), {rows, cols}, cpu_float());
  }

  // The loss on `b` (with its graph unless under a NoGradGuard) and its stats.
  std::pair<Tensor, BcStats> loss(const Batch& b) const {
    PIANOLA_CHECK(b.size > 0, "BC on an empty batch");
    PIANOLA_CHECK(b.obs_dim == obs_dim && b.act_dim == act_dim, "batch sizes do not match the student");
    const Tensor obs = as_tensor(b.obs, b.size, obs_dim), label = as_tensor(b.action, b.size, act_dim);
    const auto [mean, log_std] = heads(obs);
    const Tensor nll = nll_per_sample(mean, log_std, label, config.label_clip).mean();
    BcStats s;
    torch::NoGradGuard no_grad;
    const Tensor a = torch::clamp(label, -config.label_clip, config.label_clip);
    s.nll = nll.item<float>();
    s.action_mse = (torch::tanh(mean) - a).square().mean().item<float>();
    s.log_std_mean = log_std.mean().item<float>();
    return {nll, s};
  }

  // torch.optim.Adam's arithmetic with decoupled weight decay (droq.cpp's apply_aten).
  void adam_step_on(const std::vector<Tensor>& grads) {
    torch::NoGradGuard no_grad;
    const BcConfig& c = config;
    ++adam_step;
    const double bias_correction1 = 1.0 - std::pow(c.adam_beta1, static_cast<double>(adam_step));
    const double bias_correction2 = 1.0 - std::pow(c.adam_beta2, static_cast<double>(adam_step));
    for (size_t i = 0; i < params.size(); ++i) {
      const Tensor& g = grads[i];
      if (c.weight_decay > 0) params[i].mul_(1.0 - c.lr * c.weight_decay);
      exp_avg[i].mul_(c.adam_beta1).add_(g, 1.0 - c.adam_beta1);
      exp_avg_sq[i].mul_(c.adam_beta2).addcmul_(g, g, 1.0 - c.adam_beta2);
      const Tensor denom = exp_avg_sq[i].sqrt().div_(std::sqrt(bias_correction2)).add_(c.adam_eps);
      params[i].addcdiv_(exp_avg[i], denom, -c.lr / bias_correction1);
    }
  }

  BcStats update(const Batch& b) {
    auto [nll, stats] = loss(b);
    const std::vector<Tensor> grads = torch::autograd::grad({nll}, params);
    adam_step_on(grads);
    ++updates;
    return stats;
  }

  // ---- state -----------------------------------------------------------------------------

  static pianola::Tensor export_tensor(const std::string& name, const Tensor& t) {
    pianola::Tensor out;
    out.name = name;
    for (int64_t d : t.sizes()) out.shape.push_back(static_cast<uint32_t>(d));
    const Tensor c = t.detach().contiguous();
    out.values.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
    return out;
  }

  std::vector<pianola::Tensor> policy_tensors() const {
    std::vector<pianola::Tensor> out;
    for (size_t i = 0; i < params.size(); ++i) out.push_back(export_tensor(names[i], params[i]));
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
    a.metadata[p + "adam_step"] = std::to_string(adam_step);
    const Tensor rng = gen.get_state().contiguous();
    a.metadata[p + "rng"] = to_hex(rng.data_ptr<uint8_t>(), static_cast<size_t>(rng.numel()));
    for (size_t i = 0; i < params.size(); ++i) {
      a.tensors.push_back(export_tensor(names[i], params[i]));
      a.tensors.push_back(export_tensor(names[i] + ".adam.exp_avg", exp_avg[i]));
      a.tensors.push_back(export_tensor(names[i] + ".adam.exp_avg_sq", exp_avg_sq[i]));
    }
    return a;
  }

  // A copy of the archive's tensor `name` of shape `want`, or the error naming it.
  static Result<Tensor> stage(const Archive& a, const std::string& name, const std::vector<int64_t>& want) {
    const pianola::Tensor* t = a.find(name);
    if (t == nullptr) return not_found(std::string(kWhat) + ": tensor '" + name + "' is missing from the checkpoint");
    std::vector<int64_t> got(t->shape.begin(), t->shape.end());
    if (got != want)
      return invalid_argument(std::string(kWhat) + ": tensor '" + name + "' has shape " + shape_string(got) +
                              ", expected " + shape_string(want) + " (a checkpoint of another architecture?)");
    int64_t n = 1;
    for (int64_t d : want) n *= d;
    if (t->values.size() != static_cast<size_t>(n))
      return corrupt(std::string(kWhat) + ": tensor '" + name + "' has " + std::to_string(t->values.size()) +
                     " values for shape " + shape_string(want));
    Tensor out = torch::empty(want, cpu_float());
    std::memcpy(out.data_ptr<float>(), t->values.data(), sizeof(float) * t->values.size());
    return out;
  }

  Status check_architecture(const Archive& a, uint64_t values[5]) const {
    const std::map<std::string, std::string> mine = config.to_key_values();
    for (const char* key : {"bc.hidden", "bc.layers"}) {
      auto v = a.get(key, kWhat);
      if (!v.ok()) return v.status();
      if (*v != mine.at(key))
        return invalid_argument(std::string(kWhat) + ": the checkpoint's architecture differs: " + key + " is " + *v +
                                " in the checkpoint, " + mine.at(key) + " in this learner's config");
    }
    const std::string p = kStatePrefix;
    const char* keys[5] = {"format", "obs_dim", "act_dim", "updates", "adam_step"};
    for (int k = 0; k < 5; ++k) {
      auto v = a.get(p + keys[k], kWhat);
      if (!v.ok()) return v.status();
      if (!parse_u64(*v, values[k]))
        return corrupt(std::string(kWhat) + ": metadata '" + p + keys[k] + "' = '" + *v + "' is not a whole number");
    }
    if (values[0] != 1)
      return invalid_argument(std::string(kWhat) + ": format " + std::to_string(values[0]) +
                              " is not supported (this build reads 1)");
    if (values[1] != static_cast<uint64_t>(obs_dim) || values[2] != static_cast<uint64_t>(act_dim))
      return invalid_argument(std::string(kWhat) +
                              ": the checkpoint's architecture differs: observation/action sizes " +
                              std::to_string(values[1]) + "/" + std::to_string(values[2]) + " in the checkpoint, " +
                              std::to_string(obs_dim) + "/" + std::to_string(act_dim) + " here");
    return {};
  }

  Status load_state(const Archive& a) {
    uint64_t values[5] = {};
    PIANOLA_RETURN_IF_ERROR(check_architecture(a, values));
    const std::string rng_key = std::string(kStatePrefix) + "rng";
    auto rng_hex = a.get(rng_key, kWhat);
    if (!rng_hex.ok()) return rng_hex.status();
    std::vector<uint8_t> rng_bytes;
    if (!from_hex(*rng_hex, rng_bytes))
      return corrupt(std::string(kWhat) + ": metadata '" + rng_key + "' is not lowercase hex");

    std::vector<Tensor> staged;  // per parameter: value, exp_avg, exp_avg_sq
    for (size_t i = 0; i < names.size(); ++i) {
      for (const char* suffix : {"", ".adam.exp_avg", ".adam.exp_avg_sq"}) {
        auto t = stage(a, names[i] + suffix, shapes[i]);
        if (!t.ok()) return t.status();
        staged.push_back(std::move(t).value());
      }
    }
    // The generator validates the state's size and contents; try it on a scratch generator.
    const Tensor rng_state = torch::from_blob(rng_bytes.data(), {static_cast<int64_t>(rng_bytes.size())},
                                              torch::TensorOptions().dtype(torch::kUInt8))
                                 .clone();
    at::Generator restored = at::make_generator<at::CPUGeneratorImpl>(0);
    try {
      restored.set_state(rng_state);
    } catch (const c10::Error& e) {
      return corrupt(std::string(kWhat) + ": metadata '" + rng_key + "' is not a valid generator state (" +
                     std::to_string(rng_bytes.size()) + " bytes): " + e.what_without_backtrace());
    }

    // Commit.
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < names.size(); ++i) {
      params[i].copy_(staged[3 * i]);
      exp_avg[i].copy_(staged[3 * i + 1]);
      exp_avg_sq[i].copy_(staged[3 * i + 2]);
    }
    updates = values[3];
    adam_step = static_cast<int64_t>(values[4]);
    gen = restored;
    return {};
  }

  void mean_action(std::span<const float> obs, std::span<float> out) const {
    PIANOLA_CHECK(obs.size() == static_cast<size_t>(obs_dim), "mean_action: observation has the wrong size");
    PIANOLA_CHECK(out.size() == static_cast<size_t>(act_dim), "mean_action: action has the wrong size");
    torch::NoGradGuard no_grad;
    Tensor o = torch::empty({1, obs_dim}, cpu_float());
    std::memcpy(o.data_ptr<float>(), obs.data(), sizeof(float) * obs.size());
    const Tensor a = torch::tanh(heads(o).first).contiguous();
    std::memcpy(out.data(), a.data_ptr<float>(), sizeof(float) * out.size());
  }
};

BcStudent::BcStudent(const BcConfig& config, int obs_dim, int act_dim, uint64_t seed) : impl_(new Impl) {
  const Status valid = config.validate();
  PIANOLA_CHECK(valid.ok(), "BcStudent needs a validated config");
  PIANOLA_CHECK(obs_dim > 0 && act_dim > 0, "BcStudent needs positive observation and action sizes");
  torch::set_num_threads(config.threads);  // process-wide, idempotent
  impl_->config = config;
  impl_->obs_dim = obs_dim;
  impl_->act_dim = act_dim;
  impl_->initialize(seed);
}

BcStudent::~BcStudent() = default;

BcStats BcStudent::update(const Batch& batch) { return impl_->update(batch); }
BcStats BcStudent::evaluate(const Batch& batch) const {
  torch::NoGradGuard no_grad;
  return impl_->loss(batch).second;
}
uint64_t BcStudent::updates() const { return impl_->updates; }
std::vector<pianola::Tensor> BcStudent::policy_tensors() const { return impl_->policy_tensors(); }
Archive BcStudent::save_state() const { return impl_->save_state(); }
Status BcStudent::load_state(const Archive& archive) { return impl_->load_state(archive); }
void BcStudent::mean_action(std::span<const float> obs, std::span<float> action) const {
  impl_->mean_action(obs, action);
}
const BcConfig& BcStudent::config() const { return impl_->config; }
int BcStudent::obs_dim() const { return impl_->obs_dim; }
int BcStudent::act_dim() const { return impl_->act_dim; }

}  // namespace pianola::learner
