#include "actors/env/gravcomp.h"

#include "common/status.h"

namespace pianola::env {

GravityCompensation::GravityCompensation(const mjModel* m, const std::vector<int>& bodies)
    : mass_(static_cast<size_t>(m->nbody), 0.0),
      sub_mass_(static_cast<size_t>(m->nbody), 0.0),
      sub_moment_(3 * static_cast<size_t>(m->nbody), 0.0) {
  for (int b : bodies) {
    PIANOLA_CHECK(b > 0 && b < m->nbody, "gravity compensation of a body that is not in the model");
    mass_[static_cast<size_t>(b)] = m->body_mass[b];
  }
  // A dof moves every body below its own: it needs a force if any of those is compensated.
  std::vector<char> below(static_cast<size_t>(m->nbody), 0);
  for (int b = m->nbody - 1; b > 0; --b) {  // children come after their parents
    if (mass_[static_cast<size_t>(b)] > 0) below[static_cast<size_t>(b)] = 1;
    if (below[static_cast<size_t>(b)]) below[static_cast<size_t>(m->body_parentid[b])] = 1;
  }
  for (int v = 0; v < m->nv; ++v)
    if (below[static_cast<size_t>(m->dof_bodyid[v])]) dofs_.push_back(v);
  // Only these bodies' subtree sums are ever nonzero (the piano's 88 keys are not among them).
  for (int b = 1; b < m->nbody; ++b)
    if (below[static_cast<size_t>(b)]) bodies_.push_back(b);
}

void GravityCompensation::apply(const mjModel* m, mjData* d) {
  // Subtree sums over the bodies that have compensated bodies below them; their parents are
  // among them or the world, whose sums nothing reads.
  for (int body : bodies_) {
    const size_t b = static_cast<size_t>(body);
    sub_mass_[b] = mass_[b];
    for (int k = 0; k < 3; ++k) sub_moment_[3 * b + k] = mass_[b] * d->xipos[3 * b + k];
  }
  for (auto it = bodies_.rbegin(); it != bodies_.rend(); ++it) {
    const size_t b = static_cast<size_t>(*it);
    const size_t p = static_cast<size_t>(m->body_parentid[b]);
    if (p == 0) continue;
    sub_mass_[p] += sub_mass_[b];
    for (int k = 0; k < 3; ++k) sub_moment_[3 * p + k] += sub_moment_[3 * b + k];
  }
  mju_zero(d->qfrc_applied, m->nv);
  const double f[3] = {-m->opt.gravity[0], -m->opt.gravity[1], -m->opt.gravity[2]};  // per unit mass
  for (int v : dofs_) {
    const size_t b = static_cast<size_t>(m->dof_bodyid[v]);
    const double M = sub_mass_[b];
    const double* c = d->subtree_com + 3 * m->body_rootid[b];
    // Moment of the compensated weight about c: (S - M c) x (M-free force f), force M f.
    const double r[3] = {sub_moment_[3 * b] - M * c[0], sub_moment_[3 * b + 1] - M * c[1],
                         sub_moment_[3 * b + 2] - M * c[2]};
    const double torque[3] = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]};
    const double* cdof = d->cdof + 6 * v;
    d->qfrc_applied[v] = cdof[0] * torque[0] + cdof[1] * torque[1] + cdof[2] * torque[2] +
                         M * (cdof[3] * f[0] + cdof[4] * f[1] + cdof[5] * f[2]);
  }
}

}  // namespace pianola::env
