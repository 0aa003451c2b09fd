// The hand registry (STYLE.md point 3): every embodiment a piano task can use, one entry each.
//
// A hand model is generated in code from primitives (no meshes) from the numbers of
// ../shared/reference/robopianist-facts.md. Names inside the model carry the side's prefix
// ("rh_" / "lh_"), e.g. joint "rh_FFJ3", actuator "rh_A_FFJ3", site "rh_ffdistal_site"; so do the
// default classes a hand defines, so a right and a left hand can share one model.
//
// Thread safety: every function here is pure (no shared state); call from any thread.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "actors/env/mjcf.h"
#include "common/status.h"

namespace pianola::env {

enum class Side { kRight, kLeft };

// "rh_" or "lh_": the prefix of every name a hand of that side puts into the model.
inline const char* side_prefix(Side s) { return s == Side::kRight ? "rh_" : "lh_"; }

struct HandPlacement {
  // World pose of the forearm body (the root of the hand) before its forearm slide joints move.
  // Metres; quaternion w x y z, need not be normalised (MuJoCo normalises it).
  double pos[3] = {0.4, 0.15, 0.13};
  double quat[4] = {-0.5, -0.5, 0.5, 0.5};  // w x y z
  // Range of the along-keyboard slide (forearm_tx), metres; set from the piano width and pos[1]:
  // [-half_width - y0, half_width - y0] (right hand at y0 = +0.15: [-0.7605, 0.4605]).
  // Must satisfy lo < hi and contain 0 (the hand starts at qpos 0); see check_placement().
  double tx_range[2] = {-0.7605, 0.4605};
};

// Ok, or why `p` cannot place a hand: non-finite numbers, a zero quaternion, a tx range that is
// empty (lo >= hi) or does not contain the start position 0. Builders do not call it (they cannot
// fail); whoever reads a placement from configuration does. MuJoCo would reject some of these at
// compile time too, with a less direct message.
Status check_placement(const HandPlacement& p);

// What the task needs to know about a generated hand, in the order the task uses.
struct HandLayout {
  std::vector<std::string> actuators;                  // action order (e.g. 19 for Shadow E3M5 reduced), prefixed names
  std::vector<std::string> observed_joints;            // joint-position observation order (23), prefixed names
  std::vector<std::string> fingertip_sites;            // th, ff, mf, rf, lf, prefixed names
  std::vector<std::string> bodies;                     // every body of the hand (for gravity compensation)
  std::string forearm_body;                            // e.g. "rh_forearm" (its geoms are the forearm-collision set)
  std::vector<std::string> actuator_force_sensors;     // one per actuator, same order (energy term)
  std::vector<std::string> actuator_velocity_sensors;  // one per actuator, same order
};

// One generated hand: the MJCF pieces to put into a scene (see assemble_mjcf) and its layout.
struct HandModel {
  MjcfParts parts;
  HandLayout layout;
};

struct HandSpec {
  std::string name;         // registry key, e.g. "shadow_e3m5"
  std::string summary;      // one line for `pianola env info`
  int action_dim = 0;       // per hand
  int observed_joints = 0;  // per hand
  // Generates one hand. Never fails; validate the placement first with check_placement().
  std::function<HandModel(Side, const HandPlacement&)> build;
};

// Every hand pianola can simulate; adding one is one line here. The first entry is the default.
std::vector<HandSpec> hand_registry();

// The entry called `name`, or std::nullopt.
std::optional<HandSpec> find_hand(const std::string& name);

// Shadow Hand E3M5 as RoboPianist uses it: reduced action space (THJ5, THJ1, LFJ5 removed, THJ2
// narrowed), forearm slides tx/ty, capsule fingertips.
//
// Geometry is Menagerie 1b428b08 (robopianist era, facts sheet §2.0-§2.6), rebuilt from primitives:
// explicit inertials (3.794 kg per hand), the collision primitives of §2.3/§2.4, fitted distal
// capsules (§2.6) and, for the forearm's collision mesh, a cylinder r 0.0675 m over forearm-local
// z in [0, 0.1828] (the mesh's convex hull without its 7 mm flange ring at z 0.126-0.165) next to
// the table's box. No visual geoms: the collision geoms (group 3, which viewers hide by default) are
// the whole hand. Per hand: 25 bodies, 23 joints (21 hinges + forearm_tx/ty
// slides), 4 fixed tendons J0 = J1 + J2, 19 position actuators (17 force-limited hand actuators,
// 2 unlimited forearm ones with kp 300), 38 actuator sensors (<actuator>_frc, <actuator>_vel),
// 5 fingertip sites. The forearm slides' damping is critical for kp 300 (67.4762 N s/m).
// Gravity compensation is not in the model (the task applies it through xfrc_applied).
HandModel build_shadow_e3m5(Side side, const HandPlacement& placement);

}  // namespace pianola::env
