#include "common/policy/policy.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include <Eigen/Core>

namespace pianola::policy {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vector = Eigen::VectorXf;

struct Linear {
  RowMatrix weight;  // [out, in]
  Vector bias;       // [out]
};

std::string shape_text(const std::vector<uint32_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

Status tensor_error(const std::string& name, const std::string& problem) {
  return invalid_argument("policy tensor '" + name + "': " + problem +
                          "; export the policy again from a learner with architecture " + kArchitecture);
}

// Checks and copies one Linear layer. `in` is the expected input width (0: any, taken from the
// weight); the output width is taken from the weight unless `out` is nonzero.
Result<Linear> load_linear(const std::map<std::string, const Tensor*>& by_name, const std::string& prefix, int in,
                           int out, const std::string& why_in) {
  const std::string wname = prefix + ".weight", bname = prefix + ".bias";
  const auto wit = by_name.find(wname);
  if (wit == by_name.end()) return tensor_error(wname, "missing");
  const auto bit = by_name.find(bname);
  if (bit == by_name.end()) return tensor_error(bname, "missing");
  const Tensor& w = *wit->second;
  const Tensor& b = *bit->second;
  if (w.shape.size() != 2 || w.shape[0] == 0 || w.shape[1] == 0) {
    return tensor_error(wname, "shape " + shape_text(w.shape) + ", expected a non-empty matrix [out, in]");
  }
  if (w.shape[0] > (1u << 20) || w.shape[1] > (1u << 20)) {
    return tensor_error(wname, "shape " + shape_text(w.shape) + " is implausibly large");
  }
  const int rows = static_cast<int>(w.shape[0]), cols = static_cast<int>(w.shape[1]);
  if (in != 0 && cols != in) {
    return tensor_error(
        wname, "shape " + shape_text(w.shape) + ", expected [out, " + std::to_string(in) + "] (" + why_in + ")");
  }
  if (out != 0 && rows != out) {
    return tensor_error(wname, "shape " + shape_text(w.shape) + ", expected [" + std::to_string(out) + ", " +
                                   std::to_string(cols) + "] (the mean and log_std heads must have the same width)");
  }
  if (w.values.size() != static_cast<size_t>(rows) * static_cast<size_t>(cols)) {
    return tensor_error(wname, "has " + std::to_string(w.values.size()) + " values but shape " + shape_text(w.shape) +
                                   " needs " + std::to_string(size_t{w.shape[0]} * w.shape[1]));
  }
  if (b.shape.size() != 1 || b.shape[0] != w.shape[0]) {
    return tensor_error(bname, "shape " + shape_text(b.shape) + ", expected [" + std::to_string(rows) + "] (" + wname +
                                   " has " + std::to_string(rows) + " outputs)");
  }
  if (b.values.size() != b.shape[0]) {
    return tensor_error(bname, "has " + std::to_string(b.values.size()) + " values but shape " + shape_text(b.shape) +
                                   " needs " + std::to_string(b.shape[0]));
  }
  for (const Tensor* t : {&w, &b}) {
    const auto bad = std::find_if(t->values.begin(), t->values.end(), [](float v) { return !std::isfinite(v); });
    if (bad != t->values.end()) {
      return tensor_error(t->name, "value " + std::to_string(bad - t->values.begin()) + " is " +
                                       (std::isnan(*bad) ? "NaN" : "infinite") + "; the training run diverged");
    }
  }
  Linear l;
  l.weight = Eigen::Map<const RowMatrix>(w.values.data(), rows, cols);
  l.bias = Eigen::Map<const Vector>(b.values.data(), rows);
  return l;
}

// The optional kLogStdBoundsTensor: [min, max], finite, min <= max (float rounding may make
// droq.log_std_min < droq.log_std_max equal). Absent: the defaults.
Status load_log_std_bounds(const std::map<std::string, const Tensor*>& by_name, float& min, float& max) {
  const auto it = by_name.find(kLogStdBoundsTensor);
  if (it == by_name.end()) return Status::success();
  const Tensor& t = *it->second;
  if (t.shape != std::vector<uint32_t>{2} || t.values.size() != 2)
    return tensor_error(t.name, "shape " + shape_text(t.shape) + " with " + std::to_string(t.values.size()) +
                                    " values, expected [2] (log_std min, max)");
  if (!std::isfinite(t.values[0]) || !std::isfinite(t.values[1]) || t.values[0] > t.values[1])
    return tensor_error(t.name, "[" + std::to_string(t.values[0]) + ", " + std::to_string(t.values[1]) +
                                    "] is not a range (finite min <= max)");
  min = t.values[0];
  max = t.values[1];
  return Status::success();
}

// Exact GELU (torch.nn.GELU() default): 0.5 x (1 + erf(x / sqrt(2))), in place.
void gelu(Vector& v) {
  constexpr float kInvSqrt2 = 0.70710678118654752440f;
  float* p = v.data();
  for (Eigen::Index i = 0; i < v.size(); ++i) p[i] = 0.5f * p[i] * (1.0f + std::erf(p[i] * kInvSqrt2));
}

}  // namespace

struct MlpPolicy::Impl {
  std::vector<Linear> hidden;
  Linear mean, log_std;
  // Work buffers, sized once so that a forward pass does not allocate.
  std::vector<Vector> act;  // act[i]: output of hidden[i]
  Vector mean_out, log_std_out;
  float log_std_min = kDefaultLogStdMin, log_std_max = kDefaultLogStdMax;

  // Runs the trunk and the mean head; the log_std head too when `with_std`.
  void forward(std::span<const float> obs, bool with_std) {
    PIANOLA_CHECK(obs.size() == static_cast<size_t>(hidden.front().weight.cols()), "observation size mismatch");
    const Eigen::Map<const Vector> x(obs.data(), static_cast<Eigen::Index>(obs.size()));
    for (size_t i = 0; i < hidden.size(); ++i) {
      Vector& h = act[i];
      if (i == 0) {
        h.noalias() = hidden[i].weight * x;
      } else {
        h.noalias() = hidden[i].weight * act[i - 1];
      }
      h += hidden[i].bias;
      gelu(h);
    }
    const Vector& z = act.back();
    mean_out.noalias() = mean.weight * z;
    mean_out += mean.bias;
    if (with_std) {
      log_std_out.noalias() = log_std.weight * z;
      log_std_out += log_std.bias;
      log_std_out = log_std_out.cwiseMax(log_std_min).cwiseMin(log_std_max);
    }
  }
};

Result<MlpPolicy> MlpPolicy::from_tensors(const std::vector<Tensor>& tensors, const std::string& architecture) {
  if (architecture != kArchitecture) {
    return invalid_argument("policy architecture '" + architecture + "' is not supported (this build evaluates '" +
                            kArchitecture + "'); export the policy from a matching learner or upgrade pianola");
  }
  std::map<std::string, const Tensor*> by_name;
  for (const Tensor& t : tensors) {
    if (!by_name.emplace(t.name, &t).second) return tensor_error(t.name, "appears twice");
  }
  auto impl = std::make_unique<Impl>();
  std::vector<std::string> used;
  int width = 0;
  for (int i = 0; by_name.count("actor.fc" + std::to_string(i) + ".weight") > 0; ++i) {
    const std::string prefix = "actor.fc" + std::to_string(i);
    const std::string why =
        i == 0 ? "" : "actor.fc" + std::to_string(i - 1) + " has " + std::to_string(width) + " outputs";
    Result<Linear> l = load_linear(by_name, prefix, width, 0, why);
    if (!l.ok()) return l.status();
    width = static_cast<int>(l->weight.rows());
    impl->hidden.push_back(std::move(l).value());
    used.push_back(prefix + ".weight");
    used.push_back(prefix + ".bias");
  }
  if (impl->hidden.empty()) return tensor_error("actor.fc0.weight", "missing");
  const std::string why =
      "actor.fc" + std::to_string(impl->hidden.size() - 1) + " has " + std::to_string(width) + " outputs";
  Result<Linear> mean = load_linear(by_name, "actor.mean", width, 0, why);
  if (!mean.ok()) return mean.status();
  Result<Linear> log_std = load_linear(by_name, "actor.log_std", width, static_cast<int>(mean->weight.rows()), why);
  if (!log_std.ok()) return log_std.status();
  for (const char* n : {"actor.mean.weight", "actor.mean.bias", "actor.log_std.weight", "actor.log_std.bias"}) {
    used.emplace_back(n);
  }
  PIANOLA_RETURN_IF_ERROR(load_log_std_bounds(by_name, impl->log_std_min, impl->log_std_max));
  used.emplace_back(kLogStdBoundsTensor);
  // Any other actor.* tensor means a different network than the one evaluated here.
  for (const auto& [name, t] : by_name) {
    if (name.rfind("actor.", 0) == 0 && std::find(used.begin(), used.end(), name) == used.end()) {
      return tensor_error(name, "is not part of " + std::string(kArchitecture) + " (hidden layers must be " +
                                    "actor.fc0, actor.fc1, ... without gaps, plus actor.mean, actor.log_std and " +
                                    kLogStdBoundsTensor + ")");
    }
  }
  impl->mean = std::move(mean).value();
  impl->log_std = std::move(log_std).value();
  for (const Linear& l : impl->hidden) impl->act.push_back(Vector::Zero(l.weight.rows()));
  impl->mean_out = Vector::Zero(impl->mean.weight.rows());
  impl->log_std_out = Vector::Zero(impl->mean.weight.rows());
  return MlpPolicy(std::move(impl));
}

MlpPolicy::MlpPolicy(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MlpPolicy::MlpPolicy(MlpPolicy&&) noexcept = default;
MlpPolicy& MlpPolicy::operator=(MlpPolicy&&) noexcept = default;
MlpPolicy::~MlpPolicy() = default;

int MlpPolicy::observation_dim() const { return static_cast<int>(impl_->hidden.front().weight.cols()); }
int MlpPolicy::action_dim() const { return static_cast<int>(impl_->mean.weight.rows()); }
float MlpPolicy::log_std_min() const { return impl_->log_std_min; }
float MlpPolicy::log_std_max() const { return impl_->log_std_max; }

void MlpPolicy::do_mean_action(std::span<const float> obs, std::span<float> action) {
  impl_->forward(obs, /*with_std=*/false);
  for (size_t i = 0; i < action.size(); ++i) action[i] = std::tanh(impl_->mean_out[static_cast<Eigen::Index>(i)]);
}

void MlpPolicy::do_sample_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) {
  impl_->forward(obs, /*with_std=*/true);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (size_t i = 0; i < action.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const float eps = normal(rng);
    action[i] = std::tanh(impl_->mean_out[k] + std::exp(impl_->log_std_out[k]) * eps);
  }
}

}  // namespace pianola::policy
