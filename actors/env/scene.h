// The piano-playing scene: the 88-key piano and two hands of one registry embodiment, compiled into
// one immutable mjModel per process (STYLE.md point 7), with the indices the task reads every step.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "actors/env/broadphase.h"
#include "actors/env/hands.h"
#include "actors/env/mjcf.h"
#include "actors/env/piano.h"

namespace pianola::env {

struct SceneConfig {
  std::string hand = "shadow_e3m5";  // a hand_registry() name
  double physics_dt = 0.005;         // s per physics step (reference: 0.005)
  // false: hand geoms keep contype 1 but get conaffinity 0, so hands touch the piano but neither
  // each other nor themselves (RoboPianist's disable_hand_collisions; about 1/3 of the physics
  // time at rest is hand self-collision tests). The reference task keeps them: default true.
  bool hand_collisions = true;
  // Contact broadphase (actors/env/broadphase.h): pianola's gives MuJoCo's contacts bit for bit at a
  // fraction of the cost; mujoco runs mj_step1 as is.
  Broadphase broadphase = Broadphase::kPianola;
  int pair_pool = 256;  // candidate pairs one physics step may hand MuJoCo; more falls back to MuJoCo's own
  // Transmission and actuation on the moment matrix's nonzeros (actors/env/actuation.h): the same
  // values bit for bit; false runs MuJoCo's dense stages as they are.
  bool sparse_actuation = true;
};

// Indices into the compiled model for one hand.
struct HandIndices {
  std::vector<int> actuators;            // action order
  std::vector<int> joint_qpos;           // observed joints' qpos addresses, observation order
  std::array<int, 5> fingertip_sites{};  // th, ff, mf, rf, lf
  std::vector<int> bodies;               // gravity-compensated bodies
  int forearm_body = -1;
};

struct Scene {
  ModelPtr model;
  std::string xml;                         // the generated MJCF (for `pianola env info --xml` and debugging)
  std::string hand;                        // registry name
  std::array<int, kPianoKeys> key_qpos{};  // qpos address of each key's hinge
  std::array<int, kPianoKeys> key_geoms{};
  std::array<double, kPianoKeys> key_max_angle{};
  std::array<HandIndices, 2> hands;  // [0] right, [1] left
  int action_dim = 0;                // both hands' actuators + 1 sustain
  // The model again with SceneConfig::pair_pool placeholder pairs, for each env's ContactBroadphase;
  // null with Broadphase::kMujoco or when the model can't use it (broadphase_note says why).
  ModelPtr pair_pool;
  std::string broadphase_note;
  bool sparse_actuation = true;  // SceneConfig::sparse_actuation (Physics checks the model allows it)

  const mjModel* m() const { return model.get(); }
};

// Generates and compiles the scene. Fails with a message naming the hand and MuJoCo's complaint
// (unknown hand name, a hand configuration MuJoCo rejects).
Result<std::shared_ptr<const Scene>> build_scene(const SceneConfig& config);

// The MJCF document build_scene compiles (no compilation).
Result<std::string> scene_xml(const SceneConfig& config, HandLayout* right = nullptr, HandLayout* left = nullptr);

}  // namespace pianola::env
