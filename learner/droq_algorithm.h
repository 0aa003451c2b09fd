// DroQ (learner/droq.h) as a learner/algorithm.h Algorithm: registry entry "droq". A thin adapter
// over DroqAgent, whose numerics, state layout and config keys are unchanged:
// - config: DroqConfig::from_key_values of the job's key/values ("droq.*"; others ignored);
// - data: replay transitions, batch droq.batch_size, UTD droq.updates_per_step, warm-up
//   droq.warmup_steps, capacity droq.replay_capacity;
// - stats: critic_loss, actor_loss, q_mean, temperature_loss, entropy (window means) and
//   temperature (the window's last value), as UpdateStats defines them;
// - policy: the actor under policy::kArchitecture; state: DroqAgent::save_state's archive.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "common/status.h"
#include "learner/algorithm.h"

namespace pianola::learner {

// The registry's factory: invalid_argument naming the key when a droq.* value is bad.
Result<std::unique_ptr<Algorithm>> make_droq(const std::map<std::string, std::string>& config, const JobDims& dims,
                                             uint64_t seed);

}  // namespace pianola::learner
