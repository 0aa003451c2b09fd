// The config a fleet command hands its learners and actors (--set, --config), checked whole before
// any child starts: each child would refuse a bad key too, but later, once per child, and with the
// others already running (a supervisor would restart them in a loop).
#pragma once

#include <vector>

#include "common/cli/job_args.h"

namespace pianola {

// The env's keys, DroQ's and the BC student's, by their own tables. Theirs are pianola_droq_config,
// which links no libtorch (learner/CMakeLists.txt); the learning algorithm's name is checked by
// pianola-learner.
std::vector<ConfigCheck> job_config_checks();

}  // namespace pianola
