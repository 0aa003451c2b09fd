// How pianola steps MuJoCo 2.2.2: mj_step2 then mj_step1 (dm_control's substep order), composed
// from MuJoCo's own public stages in MuJoCo's order, with two exact replacements for work MuJoCo
// 2.2.2 does that this scene does not need:
// - collision candidates from ContactBroadphase (broadphase.h) instead of MuJoCo's bounding-sphere
//   culling;
// - transmission and actuation from SparseActuation (actuation.h) instead of MuJoCo's dense
//   nu x nv moment products.
// Each is used only where the model allows it (their *_unsupported say why not) and can be turned
// off; tests/actors/broadphase_test.cpp and actuation_test.cpp step it against mj_step2/mj_step1
// and compare the states bit by bit. MuJoCo's profiling timers (mjData::timer) are not kept.
//
// One per simulating thread (the broadphase owns a model copy). Not thread-safe.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "actors/env/actuation.h"
#include "actors/env/broadphase.h"

namespace pianola::env {

class Physics {
 public:
  // `plain`: the scene model (read, never changed; must outlive this). `pool`: the same model with
  // placeholder pairs for ContactBroadphase, or nullptr for MuJoCo's own collision pipeline.
  // `sparse_actuation`: use SparseActuation where the model allows it.
  Physics(const mjModel* plain, const mjModel* pool, bool sparse_actuation);
  Physics(const Physics&) = delete;
  Physics& operator=(const Physics&) = delete;

  // The model to step with (same sizes as `plain`: an mjData made from either works with both).
  const mjModel* model() const { return broadphase_ ? broadphase_->model() : plain_; }
  void step(mjData* d);     // one physics step: mj_step2 then mj_step1
  void forward(mjData* d);  // mj_forward

  const ContactBroadphase* broadphase() const { return broadphase_.get(); }
  const std::optional<SparseActuation>& actuation() const { return actuation_; }
  // Why sparse actuation is off although asked for (empty if it is on or was not asked for).
  const std::string& actuation_note() const { return actuation_note_; }
  // For people: "sparse (46 moment nonzeros of 5092)", "mujoco: <why>" or "mujoco (turned off)".
  std::string actuation_summary() const;

 private:
  void step1(mjData* d);
  void step2(mjData* d);

  const mjModel* plain_;
  std::unique_ptr<ContactBroadphase> broadphase_;
  std::optional<SparseActuation> actuation_;
  std::string actuation_note_;
};

}  // namespace pianola::env
