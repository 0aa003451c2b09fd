#include "actors/env/physics.h"

#include "common/status.h"

namespace pianola::env {

Physics::Physics(const mjModel* plain, const mjModel* pool, bool sparse_actuation) : plain_(plain) {
  PIANOLA_CHECK(plain != nullptr);
  if (pool) broadphase_ = std::make_unique<ContactBroadphase>(plain, pool);
  if (sparse_actuation) {
    if (auto why = sparse_actuation_unsupported(plain)) {
      actuation_note_ = *why;
    } else {
      actuation_.emplace(plain);
    }
  }
}

std::string Physics::actuation_summary() const {
  if (actuation_)
    return "sparse (" + std::to_string(actuation_->nonzeros()) + " moment nonzeros of " +
           std::to_string(plain_->nu * plain_->nv) + ")";
  return actuation_note_.empty() ? "mujoco (turned off)" : "mujoco: " + actuation_note_;
}

void Physics::step1(mjData* d) {
  // mj_step1 of MuJoCo 2.2.2: mj_checkPos, mj_checkVel, mj_fwdPosition (with the broadphase
  // between its inertia and collision stages, and the transmission replaced), the position
  // sensors and energy, mj_fwdVelocity (replaced), the velocity sensors and energy, the control
  // callback.
  const mjModel* m = model();
  mj_checkPos(m, d);
  mj_checkVel(m, d);
  mj_kinematics(m, d);
  mj_comPos(m, d);
  mj_camlight(m, d);
  mj_tendon(m, d);
  mj_crb(m, d);
  mj_factorM(m, d);
  if (broadphase_) broadphase_->prepare(d);
  mj_collision(m, d);
  mj_makeConstraint(m, d);
  if (actuation_) {
    actuation_->transmission(m, d);
  } else {
    mj_transmission(m, d);
  }
  mj_projectConstraint(m, d);
  mj_sensorPos(m, d);
  mj_energyPos(m, d);
  if (actuation_) {
    actuation_->velocity(m, d);
  } else {
    mj_fwdVelocity(m, d);
  }
  mj_sensorVel(m, d);
  mj_energyVel(m, d);
  if (mjcb_control) mjcb_control(m, d);
}

void Physics::step2(mjData* d) {
  const mjModel* m = model();
  if (!actuation_) {
    mj_step2(m, d);
    return;
  }
  // mj_step2 of MuJoCo 2.2.2 with the actuation stage replaced (sparse actuation excludes the
  // implicit integrator, whose stage is not public in 2.2.2).
  actuation_->actuation(m, d);
  mj_fwdAcceleration(m, d);
  mj_fwdConstraint(m, d);
  mj_sensorAcc(m, d);
  mj_checkAcc(m, d);
  if (m->opt.enableflags & mjENBL_FWDINV) mj_compareFwdInv(m, d);
  mj_Euler(m, d);
}

void Physics::step(mjData* d) {
  step2(d);
  step1(d);
}

void Physics::forward(mjData* d) {
  // MuJoCo's own mj_forward (its transmission and actuation write the same values); the broadphase
  // needs the poses first, and mj_forward recomputes the same poses and collides the prepared pairs.
  if (broadphase_) {
    mj_kinematics(model(), d);
    broadphase_->prepare(d);
  }
  mj_forward(model(), d);
}

}  // namespace pianola::env
