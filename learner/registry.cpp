#include "learner/registry.h"

#include "learner/bc_algorithm.h"
#include "learner/droq_algorithm.h"

namespace pianola::learner {

std::vector<AlgorithmSpec> algorithm_registry() {
  return {
      {"droq",
       "DroQ: SAC with dropout + LayerNorm Q ensembles (learner/droq.h)",
       make_droq,
       {{"droq.hidden", "32"}, {"droq.layers", "2"}, {"droq.batch_size", "8"}, {"droq.warmup_steps", "8"}}},
      {"bc",
       "behaviour cloning: the DAgger student, NLL of expert labels (learner/bc.h)",
       make_bc,
       {{"bc.hidden", "32"}, {"bc.layers", "2"}, {"bc.batch_size", "8"}, {"bc.warmup_steps", "8"}}},
  };
}

std::optional<AlgorithmSpec> find_algorithm(const std::string& name) {
  for (auto& spec : algorithm_registry())
    if (spec.name == name) return spec;
  return std::nullopt;
}

Result<AlgorithmSpec> algorithm_for(const std::map<std::string, std::string>& config) {
  const auto it = config.find(kAlgorithmKey);
  if (it == config.end()) return algorithm_registry().front();
  if (auto spec = find_algorithm(it->second)) return *spec;
  std::string known;
  for (const auto& spec : algorithm_registry()) known += (known.empty() ? "" : ", ") + spec.name;
  return invalid_argument(std::string(kAlgorithmKey) + " = '" + it->second +
                          "' is not a learning algorithm of this build; known: " + known);
}

Result<std::unique_ptr<Algorithm>> make_algorithm(const std::map<std::string, std::string>& config, const JobDims& dims,
                                                  uint64_t seed) {
  auto spec = algorithm_for(config);
  if (!spec.ok()) return spec.status();
  return spec->make(config, dims, seed);
}

}  // namespace pianola::learner
