// Gravity compensation for a set of bodies, as joint forces (MuJoCo 2.2.2 has no `gravcomp`).
//
// The reference task cancels each hand body's weight. Doing that through xfrc_applied makes MuJoCo
// call mj_applyFT once per body per physics step (a full Jacobian, zeroed and multiplied, for each
// of the 50 hand bodies): about a quarter of a physics step. The same joint forces in one pass:
// for every dof, the weight of the compensated bodies below it, as a wrench about the com-based
// frame MuJoCo's motion axes (cdof) use: tau = cdof_rot . ((S - M c) x f) + cdof_lin . (M f), with
// M and S the compensated mass and mass-weighted centre below the dof's body, c the root's subtree
// centre of mass and f = -gravity. tests/actors/env_test.cpp checks it against mj_applyFT.
#pragma once

#include <vector>

#include <mujoco/mujoco.h>

namespace pianola::env {

class GravityCompensation {
 public:
  GravityCompensation(const mjModel* m, const std::vector<int>& bodies);

  // Overwrites d->qfrc_applied with the joint forces that hold up the bodies' weight. Needs d's
  // positions (mj_kinematics and mj_comPos: after mj_step1 or mj_forward); the next mj_step2 uses it.
  void apply(const mjModel* m, mjData* d);

 private:
  std::vector<double> mass_;        // per body: its mass if compensated, else 0
  std::vector<double> sub_mass_;    // per body, this pass: compensated mass of its subtree
  std::vector<double> sub_moment_;  // per body x 3, this pass: compensated mass-weighted position
  std::vector<int> dofs_;           // dofs with compensated bodies below them
  std::vector<int> bodies_;         // bodies with compensated bodies in their subtree, ascending
};

}  // namespace pianola::env
