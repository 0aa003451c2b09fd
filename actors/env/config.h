// The env's settings as "key = value" text (STYLE.md point 5): how a job's effective config (JobSpec
// config, checkpoints) names the scene and task. Keys: scene.hand, scene.hand_collisions,
// task.reward (ot|none), task.gravity_compensation, task.wrong_press_termination, task.energy_coef,
// task.ot_delta, task.ot_margin, task.forearm_weight. Unknown scene./task. keys are errors.
#pragma once

#include <map>
#include <string>

#include "actors/env/scene.h"
#include "actors/env/task.h"

namespace pianola::env {

struct EnvSettings {
  SceneConfig scene;
  TaskConfig task;

  std::map<std::string, std::string> to_key_values() const;
  // Applies scene.* and task.* keys over the defaults, ignoring other prefixes; errors name the key.
  static Result<EnvSettings> from_key_values(const std::map<std::string, std::string>& kv);
};

}  // namespace pianola::env
