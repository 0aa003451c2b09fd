// MuJoCo 2.2.2's transmission and actuation stages without its dense nu x nv moment matrix work:
// the same actuator_length, actuator_moment, actuator_velocity, actuator_force and qfrc_actuator,
// bit for bit.
//
// Why. MuJoCo 2.2.2 stores actuator_moment dense. Every physics step mj_transmission zeroes all of
// it (38 x 134 doubles in the piano scene), mj_fwdVelocity multiplies it with qvel and
// mj_fwdActuation multiplies its transpose with the forces: about 6 % of a physics step, for 46
// nonzeros. This does the same on the nonzeros only.
//
// Why bit for bit. Where this applies, every moment row has at most two nonzeros (a hinge or slide
// joint: one; a fixed tendon over at most two joints: two) and every dof is moved by at most two
// actuators. Every sum MuJoCo forms therefore has at most two nonzero terms among its zeros, and
// its value does not depend on the order in which MuJoCo adds them: each sum here starts from +0
// and adds the nonzero terms, which gives the same bits, signed zeros included.
//
// Checked by tests/actors/actuation_test.cpp against mj_transmission, mj_fwdVelocity and
// mj_fwdActuation (random, out-of-range and non-finite controls, force limits, disabled flags).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

namespace pianola::env {

// Why a compiled model can't use SparseActuation, or nullopt if it can.
std::optional<std::string> sparse_actuation_unsupported(const mjModel* m);

class SparseActuation {
 public:
  // sparse_actuation_unsupported(m) must be nullopt. Keeps no pointer to m.
  explicit SparseActuation(const mjModel* m);

  // mj_transmission: actuator_length and actuator_moment (needs mj_tendon's ten_length and ten_J).
  // Entries outside the moment's sparsity pattern are left as they are: zero, as mj_makeData,
  // mj_resetData and MuJoCo's own mj_transmission leave them.
  void transmission(const mjModel* m, mjData* d) const;
  // mj_fwdVelocity: ten_velocity, actuator_velocity, then MuJoCo's mj_comVel, mj_passive,
  // mj_referenceConstraint and mj_rne without acceleration into qfrc_bias.
  void velocity(const mjModel* m, mjData* d) const;
  // mj_fwdActuation: actuator_force and qfrc_actuator.
  void actuation(const mjModel* m, mjData* d);

  // Moment nonzeros in all (the dense matrix has nu x nv entries).
  int nonzeros() const { return static_cast<int>(entries_.size()); }

 private:
  // One moment nonzero, in column `dof`; from a joint (`tendon_nz` < 0, value = gear) or from a
  // tendon's ten_J nonzero number `tendon_nz` (value = ten_J * gear).
  struct Entry {
    int dof, tendon_nz;
  };
  std::vector<Entry> entries_;  // by actuator, then dof
  std::vector<int> row_adr_;    // nu + 1: entries_ of actuator i are [row_adr_[i], row_adr_[i + 1])
  std::vector<double> ctrl_;    // nu: the clamped controls of the current pass
};

}  // namespace pianola::env
