// The hand registry (STYLE.md point 3): every embodiment a piano task can use, one entry each.
//
// A hand model is generated in code from primitives (no meshes) from the numbers of
// ../shared/reference/robopianist-facts.md. Names inside the model carry the side's prefix
// ("rh_" / "lh_"), e.g. joint "rh_FFJ3", actuator "rh_A_FFJ3", site "rh_ffdistal_site".
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "actors/env/mjcf.h"

namespace pianola::env {

enum class Side { kRight, kLeft };

inline const char* side_prefix(Side s) { return s == Side::kRight ? "rh_" : "lh_"; }

struct HandPlacement {
  // World pose of the forearm body (the root of the hand) before its forearm slide joints move.
  double pos[3] = {0.4, 0.15, 0.13};
  double quat[4] = {-0.5, -0.5, 0.5, 0.5};  // w x y z
  // Range of the along-keyboard slide (forearm_tx), metres; set from the piano width and pos[1].
  double tx_range[2] = {-0.7605, 0.4605};
};

// What the task needs to know about a generated hand, in the order the task uses.
struct HandLayout {
  std::vector<std::string> actuators;       // action order (e.g. 19 for Shadow E3M5 reduced), prefixed names
  std::vector<std::string> observed_joints; // joint-position observation order (23), prefixed names
  std::vector<std::string> fingertip_sites; // th, ff, mf, rf, lf, prefixed names
  std::vector<std::string> bodies;          // every body of the hand (for gravity compensation)
  std::string forearm_body;                 // e.g. "rh_forearm" (its geoms are the forearm-collision set)
  std::vector<std::string> actuator_force_sensors;     // one per actuator, same order (energy term)
  std::vector<std::string> actuator_velocity_sensors;  // one per actuator, same order
};

struct HandModel {
  MjcfParts parts;
  HandLayout layout;
};

struct HandSpec {
  std::string name;     // registry key, e.g. "shadow_e3m5"
  std::string summary;  // one line for `pianola env info`
  int action_dim = 0;   // per hand
  int observed_joints = 0;  // per hand
  std::function<HandModel(Side, const HandPlacement&)> build;
};

// Every hand pianola can simulate; adding one is one line here. The first entry is the default.
std::vector<HandSpec> hand_registry();

// The entry called `name`, or std::nullopt.
std::optional<HandSpec> find_hand(const std::string& name);

// Shadow Hand E3M5 as RoboPianist uses it: reduced action space (THJ5, THJ1, LFJ5 removed, THJ2
// narrowed), forearm slides tx/ty, capsule fingertips.
HandModel build_shadow_e3m5(Side side, const HandPlacement& placement);

}  // namespace pianola::env
