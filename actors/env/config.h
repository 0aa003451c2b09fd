// The env's settings as "key = value" text (STYLE.md point 5): how a job's effective config (JobSpec
// config, checkpoints) names the scene and task. Keys: scene.hand, scene.hand_collisions,
// task.reward (ot|none), task.gravity_compensation, task.wrong_press_termination, task.energy_coef,
// task.ot_delta, task.ot_margin, task.forearm_weight. Parsed strictly by the common field table
// (common/config.h): scene.hand one of hand_registry(), task.reward one of reward_variants(), bools
// true|false, the coefficients finite decimals >= 0 (task.ot_margin > 0); unknown scene./task. keys
// are errors naming the key and the nearest known one.
#pragma once

#include <map>
#include <string>

#include "actors/env/scene.h"
#include "actors/env/task.h"

namespace pianola::env {

struct EnvSettings {
  SceneConfig scene;
  TaskConfig task;

  // Canonical text of every key: bools true|false, doubles "%.17g" (byte-identical to what earlier
  // versions wrote, so their checkpoints and job configs read back the same).
  std::map<std::string, std::string> to_key_values() const;
  // Applies scene.* and task.* keys over the defaults, ignoring other prefixes (a checkpoint's whole
  // metadata may be passed); the first bad key is an invalid_argument naming the key, the value and
  // what is expected.
  static Result<EnvSettings> from_key_values(const std::map<std::string, std::string>& kv);
};

}  // namespace pianola::env
