// The learning-algorithm registry (STYLE.md point 3): every algorithm the learner service can run,
// one entry each. The service picks one by the config key kAlgorithmKey ("learner.algorithm",
// learner/algorithm.h); without it, the first entry (droq: the learner as it always was).
// tests/learner/registry_test.cpp constructs, trains, saves and restores every entry.
//
// Thread safety: every function here is pure (no shared state); call from any thread.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/status.h"
#include "learner/algorithm.h"

namespace pianola::learner {

// Builds an algorithm from the job's whole key/value config (each algorithm reads its own prefix
// and ignores the rest), the job's sizes and the seed of all its randomness. Bad config values are
// an invalid_argument Status naming the key.
using AlgorithmFactory = std::function<Result<std::unique_ptr<Algorithm>>(
    const std::map<std::string, std::string>& config, const JobDims& dims, uint64_t seed)>;

struct AlgorithmSpec {
  std::string name;     // registry key and kAlgorithmKey value, e.g. "droq"
  std::string summary;  // one line for usage text and logs
  AlgorithmFactory make;
  // Keys that make a small, fast instance (narrow networks, small batches): the registry test's
  // sizes, and a quick way to smoke-test an entry by hand (--set).
  std::map<std::string, std::string> small_config;
};

// Every algorithm; adding one is one line here. The first entry is the default.
std::vector<AlgorithmSpec> algorithm_registry();

// The entry called `name`, or std::nullopt.
std::optional<AlgorithmSpec> find_algorithm(const std::string& name);

// The entry `config` names under kAlgorithmKey (the first entry when absent); an unknown name is
// an invalid_argument listing the known ones.
Result<AlgorithmSpec> algorithm_for(const std::map<std::string, std::string>& config);

// algorithm_for(config).make(config, dims, seed).
Result<std::unique_ptr<Algorithm>> make_algorithm(const std::map<std::string, std::string>& config, const JobDims& dims,
                                                  uint64_t seed);

}  // namespace pianola::learner
