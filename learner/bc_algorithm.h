// The DAgger student (learner/bc.h) as a learner/algorithm.h Algorithm: registry entry "bc".
// A thin adapter over BcStudent:
// - config: BcConfig::from_key_values of the job's key/values ("bc.*"; others ignored);
// - data: replay transitions whose `action` is the EXPERT's label for the state (the collectors
//   relabel every visited state; the replay rebuilds the goal window, so Batch.obs is the full
//   observation), batch bc.batch_size, bc.updates_per_step gradient steps per collected step,
//   warm-up bc.warmup_steps (the expert trajectories), capacity bc.replay_capacity (DAgger trains
//   on everything collected so far);
// - stats: bc_nll, bc_action_mse, bc_log_std_mean (window means), as BcStats defines them;
// - policy: the student under policy::kArchitecture (actors and collectors run it with the Eigen
//   MlpPolicy); state: BcStudent::save_state's archive.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "common/status.h"
#include "learner/algorithm.h"

namespace pianola::learner {

// The registry's factory: invalid_argument naming the key when a bc.* value is bad.
Result<std::unique_ptr<Algorithm>> make_bc(const std::map<std::string, std::string>& config, const JobDims& dims,
                                           uint64_t seed);

}  // namespace pianola::learner
