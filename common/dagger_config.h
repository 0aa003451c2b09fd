// DAgger collection settings (RP1M++, ../shared/reference/omnipianist-facts.md §2): a plain struct
// with documented defaults (STYLE.md point 5), keys "dagger.<field>", read strictly from a dagger
// job's config by the collectors (collector/dagger_sink.h), the student's learner
// (learner/service.cpp) and the front door's config checks, and stored with the data.
// The paper leaves the target return open; here it is relative to the expert's own return on the
// clip, so one value fits clips of any length and difficulty. Return alone is a weak proxy for
// playing (measured: a student at 0.93 of the expert's return played at F1 0.48 against the
// expert's 0.74, the energy and fingering terms dominate), so by default a student evaluation
// episode must also reach target_f1_fraction of the expert's F1.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "common/status.h"

namespace pianola {

struct DaggerConfig {
  std::string expert_job;               // the specialist job whose newest checkpoint is the expert (required)
  double min_expert_f1 = 0.75;          // an expert playing its clip below this F1 is refused (paper: 0.75 good)
  double expert_wait_s = 60;            // how long a collector waits for the expert's checkpoint on the bus
  double target_return_fraction = 0.9;  // done when a student episode's return >= this x the expert's
  double target_f1_fraction = 0.9;      // and a student evaluation (mean action) F1 >= this x the expert's (0: off)
  int64_t max_trajectories = 200;       // budget: trajectories collected (warm-up included) before giving up
  int warmup_trajectories = 5;          // expert trajectories before the student trains (paper: 5)
  double resend_s = 10;                 // a collector resends a trajectory no recorder acknowledged this long
  int max_unacked = 64;                 // trajectories a collector keeps for the recorder
  bool require_recorder = true;         // the job succeeds only once a recorder has every trajectory on disk

  // "dagger.expert_job = j1" ... one line per field, sorted.
  std::map<std::string, std::string> to_key_values() const;
  // Applies "dagger.*" keys of `kv` over the defaults; unknown "dagger." keys and bad values are
  // errors naming the key; other prefixes are ignored. expert_job is not checked here (a template
  // config may leave it to the scheduler): require_expert() does.
  static Result<DaggerConfig> from_key_values(const std::map<std::string, std::string>& kv);
  // Ok when expert_job is set, else the error saying what to give.
  Status require_expert() const;
};

}  // namespace pianola
