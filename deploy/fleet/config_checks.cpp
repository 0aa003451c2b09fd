#include "deploy/fleet/config_checks.h"

#include "actors/env/config.h"
#include "common/dagger_config.h"
#include "learner/bc_config.h"
#include "learner/droq_config.h"

namespace pianola {

std::vector<ConfigCheck> job_config_checks() {
  return {[](const auto& kv) { return env::EnvSettings::from_key_values(kv).status(); },
          [](const auto& kv) { return learner::DroqConfig::from_key_values(kv).status(); },
          [](const auto& kv) { return learner::BcConfig::from_key_values(kv).status(); },
          [](const auto& kv) { return DaggerConfig::from_key_values(kv).status(); }};
}

}  // namespace pianola
