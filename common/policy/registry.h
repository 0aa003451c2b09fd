// The policy registry: architecture name -> loader, one explicit list (STYLE.md point 3). The name is
// what a PolicyWeights sample carries in `architecture` and a checkpoint in "policy.architecture";
// the tensors are the PolicyWeights' own (a checkpoint's "policy/" tensors with that prefix
// removed). Adding an architecture is one line in policy_registry() plus its network; the registry
// test (tests/common/policy_test.cpp) builds and runs every entry.
//
// Loading never aborts on bad input: an unknown name, a missing tensor, a wrong shape or a
// non-finite value is an invalid_argument Status that names it.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/messages.h"
#include "common/policy/interface.h"
#include "common/status.h"

namespace pianola::policy {

// One tensor an architecture's network carries: its name and row-major shape.
struct TensorShape {
  std::string name;
  std::vector<uint32_t> shape;
};

struct PolicyArchitecture {
  std::string name;     // e.g. kArchitecture (common/policy/policy.h)
  std::string summary;  // one line, for help texts
  // Builds the network from its tensors; validates names, shapes and finiteness and copies the
  // weights. Tensors the architecture does not use may be ignored (as MlpPolicy ignores critics).
  Result<std::unique_ptr<Policy>> (*load)(const std::vector<Tensor>& tensors);
  // The tensors a network of this architecture has for the given observation and action widths (its
  // default hidden sizes): what a learner exports, and what tests fill with synthetic values.
  std::vector<TensorShape> (*tensor_shapes)(int observation_dim, int action_dim);
};

// Every architecture this build can run, the Eigen DroQ MLP first.
std::vector<PolicyArchitecture> policy_registry();

// The entry named `name`, if any.
std::optional<PolicyArchitecture> find_policy_architecture(const std::string& name);

// "a, b, c": the registry's names, for messages.
std::string known_architectures();

// Loads a policy of architecture `architecture` from `tensors`. An unknown name is an
// invalid_argument that names it and the known ones; the loader's errors name the tensor.
Result<std::unique_ptr<Policy>> load_policy(const std::string& architecture, const std::vector<Tensor>& tensors);

// The policy a learner's checkpoint carries: its "policy.architecture" metadata and "policy/"
// tensors (prefix removed). Errors name `what` (e.g. the file): an archive without a policy ("not
// a pianola learner checkpoint") or the loader's error.
Result<std::unique_ptr<Policy>> load_checkpoint_policy(const Archive& archive, const std::string& what);

}  // namespace pianola::policy
