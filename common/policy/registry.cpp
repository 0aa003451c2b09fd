#include "common/policy/registry.h"

#include <utility>

#include "common/policy/policy.h"

namespace pianola::policy {
namespace {

Result<std::unique_ptr<Policy>> load_mlp(const std::vector<Tensor>& tensors) {
  Result<MlpPolicy> p = MlpPolicy::from_tensors(tensors, kArchitecture);
  if (!p.ok()) return p.status();
  return std::unique_ptr<Policy>(std::make_unique<MlpPolicy>(std::move(p).value()));
}

// The learner's DroQ actor (learner/droq.h): 3 hidden layers of 256.
std::vector<TensorShape> mlp_shapes(int observation_dim, int action_dim) {
  constexpr uint32_t kHidden = 256;
  constexpr int kDepth = 3;
  const auto obs = static_cast<uint32_t>(observation_dim), act = static_cast<uint32_t>(action_dim);
  std::vector<TensorShape> out;
  uint32_t in = obs;
  for (int i = 0; i < kDepth; ++i) {
    const std::string prefix = "actor.fc" + std::to_string(i);
    out.push_back({prefix + ".weight", {kHidden, in}});
    out.push_back({prefix + ".bias", {kHidden}});
    in = kHidden;
  }
  for (const char* head : {"actor.mean", "actor.log_std"}) {
    out.push_back({std::string(head) + ".weight", {act, in}});
    out.push_back({std::string(head) + ".bias", {act}});
  }
  return out;
}

}  // namespace

std::vector<PolicyArchitecture> policy_registry() {
  return {
      {kArchitecture, "DroQ actor: GELU MLP, tanh-squashed Gaussian head (Eigen, no libtorch)", &load_mlp, &mlp_shapes},
  };
}

std::optional<PolicyArchitecture> find_policy_architecture(const std::string& name) {
  for (PolicyArchitecture& a : policy_registry()) {
    if (a.name == name) return std::move(a);
  }
  return std::nullopt;
}

std::string known_architectures() {
  std::string s;
  for (const PolicyArchitecture& a : policy_registry()) s += (s.empty() ? "" : ", ") + a.name;
  return s;
}

Result<std::unique_ptr<Policy>> load_policy(const std::string& architecture, const std::vector<Tensor>& tensors) {
  const std::optional<PolicyArchitecture> a = find_policy_architecture(architecture);
  if (!a) {
    return invalid_argument("unknown policy architecture '" + architecture +
                            "' (this build knows: " + known_architectures() +
                            "); export the policy from a learner with a known architecture or upgrade pianola");
  }
  return a->load(tensors);
}

Result<std::unique_ptr<Policy>> load_checkpoint_policy(const Archive& archive, const std::string& what) {
  auto arch = archive.get("policy.architecture", what);
  if (!arch.ok()) return arch.status().with_context("not a pianola learner checkpoint");
  std::vector<Tensor> tensors;
  for (const auto& t : archive.tensors) {
    if (t.name.rfind("policy/", 0) != 0) continue;
    Tensor c = t;
    c.name = t.name.substr(7);
    tensors.push_back(std::move(c));
  }
  auto loaded = load_policy(*arch, tensors);
  if (!loaded.ok()) return loaded.status().with_context(what);
  return loaded;
}

}  // namespace pianola::policy
