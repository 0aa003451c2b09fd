#include "actors/env/actuation.h"

#include <algorithm>

#include "common/status.h"

namespace pianola::env {
namespace {

// mju_clip: NaN passes through.
inline double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

bool is_scalar_joint(const mjModel* m, int j) { return m->jnt_type[j] == mjJNT_HINGE || m->jnt_type[j] == mjJNT_SLIDE; }

}  // namespace

std::optional<std::string> sparse_actuation_unsupported(const mjModel* m) {
  if (!mj_isSparse(m)) return std::string("the model uses dense Jacobians (nv < 60, or option jacobian=\"dense\")");
  if (m->na > 0) return std::string("the model has actuators with activation dynamics");
  if (m->opt.integrator == mjINT_IMPLICIT)
    return std::string("the model uses the implicit integrator (its MuJoCo 2.2.2 stage is not public)");
  for (int t = 0; t < m->ntendon; ++t) {
    const int adr = m->tendon_adr[t], num = m->tendon_num[t];
    for (int w = adr; w < adr + num; ++w)
      if (m->wrap_type[w] != mjWRAP_JOINT)
        return "tendon " + std::to_string(t) + " is spatial (only fixed tendons are supported)";
    if (num > 2) return "tendon " + std::to_string(t) + " couples " + std::to_string(num) + " joints (at most 2)";
    if (num == 2 && m->wrap_objid[adr] == m->wrap_objid[adr + 1])
      return "tendon " + std::to_string(t) + " names the same joint twice";
  }
  std::vector<int> per_dof(static_cast<size_t>(m->nv), 0);
  for (int i = 0; i < m->nu; ++i) {
    const std::string which = "actuator " + std::to_string(i);
    if (m->actuator_dyntype[i] != mjDYN_NONE) return which + " has activation dynamics";
    if (m->actuator_gaintype[i] != mjGAIN_FIXED && m->actuator_gaintype[i] != mjGAIN_AFFINE)
      return which + " has a muscle or user gain";
    if (m->actuator_biastype[i] != mjBIAS_NONE && m->actuator_biastype[i] != mjBIAS_AFFINE)
      return which + " has a muscle or user bias";
    const int id = m->actuator_trnid[2 * i];
    switch (m->actuator_trntype[i]) {
      case mjTRN_JOINT:
      case mjTRN_JOINTINPARENT:
        if (!is_scalar_joint(m, id)) return which + " drives a ball or free joint";
        ++per_dof[static_cast<size_t>(m->jnt_dofadr[id])];
        break;
      case mjTRN_TENDON:
        for (int w = m->tendon_adr[id]; w < m->tendon_adr[id] + m->tendon_num[id]; ++w)
          ++per_dof[static_cast<size_t>(m->jnt_dofadr[m->wrap_objid[w]])];
        break;
      default:
        return which + " has a site or slider-crank transmission";
    }
  }
  for (int v = 0; v < m->nv; ++v)
    if (per_dof[static_cast<size_t>(v)] > 2)
      return "dof " + std::to_string(v) + " is moved by " + std::to_string(per_dof[static_cast<size_t>(v)]) +
             " actuators (at most 2)";
  return std::nullopt;
}

SparseActuation::SparseActuation(const mjModel* m) : ctrl_(static_cast<size_t>(m->nu), 0.0) {
  PIANOLA_CHECK(!sparse_actuation_unsupported(m).has_value(), "sparse_actuation_unsupported() must be checked first");
  row_adr_.push_back(0);
  for (int i = 0; i < m->nu; ++i) {
    const int id = m->actuator_trnid[2 * i];
    if (m->actuator_trntype[i] == mjTRN_TENDON) {
      // mj_tendon lays a fixed tendon's row out by dof; its nonzero k is ten_J[ten_J_rowadr + k].
      std::vector<int> dofs;
      for (int w = m->tendon_adr[id]; w < m->tendon_adr[id] + m->tendon_num[id]; ++w)
        dofs.push_back(m->jnt_dofadr[m->wrap_objid[w]]);
      std::sort(dofs.begin(), dofs.end());
      for (size_t k = 0; k < dofs.size(); ++k) entries_.push_back({dofs[k], static_cast<int>(k)});
    } else {
      entries_.push_back({m->jnt_dofadr[id], -1});
    }
    row_adr_.push_back(static_cast<int>(entries_.size()));
  }
}

void SparseActuation::transmission(const mjModel* m, mjData* d) const {
  const int nv = m->nv;
  for (int i = 0; i < m->nu; ++i) {
    const int id = m->actuator_trnid[2 * i];
    const double gear = m->actuator_gear[6 * i];
    double* row = d->actuator_moment + static_cast<size_t>(i) * static_cast<size_t>(nv);
    if (m->actuator_trntype[i] == mjTRN_TENDON) {
      d->actuator_length[i] = d->ten_length[id] * gear;
      const int adr = d->ten_J_rowadr[id];
      for (int k = row_adr_[static_cast<size_t>(i)]; k < row_adr_[static_cast<size_t>(i) + 1]; ++k) {
        const Entry& e = entries_[static_cast<size_t>(k)];
        row[e.dof] = d->ten_J[adr + e.tendon_nz] * gear;
      }
    } else {
      d->actuator_length[i] = d->qpos[m->jnt_qposadr[id]] * gear;
      row[entries_[static_cast<size_t>(row_adr_[static_cast<size_t>(i)])].dof] = gear;
    }
  }
}

void SparseActuation::velocity(const mjModel* m, mjData* d) const {
  for (int t = 0; t < m->ntendon; ++t) {
    double v = 0;
    const int adr = d->ten_J_rowadr[t];
    for (int k = adr; k < adr + d->ten_J_rownnz[t]; ++k) v += d->ten_J[k] * d->qvel[d->ten_J_colind[k]];
    d->ten_velocity[t] = v;
  }
  const size_t nv = static_cast<size_t>(m->nv);
  for (int i = 0; i < m->nu; ++i) {
    const double* row = d->actuator_moment + static_cast<size_t>(i) * nv;
    double v = 0;
    for (int k = row_adr_[static_cast<size_t>(i)]; k < row_adr_[static_cast<size_t>(i) + 1]; ++k) {
      const int dof = entries_[static_cast<size_t>(k)].dof;
      v += row[dof] * d->qvel[dof];
    }
    d->actuator_velocity[i] = v;
  }
  mj_comVel(m, d);
  mj_passive(m, d);
  mj_referenceConstraint(m, d);
  mj_rne(m, d, 0, d->qfrc_bias);
}

void SparseActuation::actuation(const mjModel* m, mjData* d) {
  const int nu = m->nu;
  mju_zero(d->qfrc_actuator, m->nv);
  mju_zero(d->actuator_force, nu);
  if (nu == 0 || (m->opt.disableflags & mjDSBL_ACTUATION)) return;

  const bool clamp = !(m->opt.disableflags & mjDSBL_CLAMPCTRL);
  for (int i = 0; i < nu; ++i) {
    const double* range = m->actuator_ctrlrange + 2 * i;
    ctrl_[static_cast<size_t>(i)] =
        clamp && m->actuator_ctrllimited[i] ? clip(d->ctrl[i], range[0], range[1]) : d->ctrl[i];
  }
  for (int i = 0; i < nu; ++i) {
    if (mju_isBad(ctrl_[static_cast<size_t>(i)])) {
      mj_warning(d, mjWARN_BADCTRL, i);
      std::fill(ctrl_.begin(), ctrl_.end(), 0.0);
      break;
    }
  }

  double* force = d->actuator_force;
  for (int i = 0; i < nu; ++i) {
    const double len = d->actuator_length[i], vel = d->actuator_velocity[i];
    const double* g = m->actuator_gainprm + mjNGAIN * i;
    const double gain = m->actuator_gaintype[i] == mjGAIN_FIXED ? g[0] : g[0] + g[1] * len + g[2] * vel;
    force[i] = gain * ctrl_[static_cast<size_t>(i)];
    const double* b = m->actuator_biasprm + mjNBIAS * i;
    const double bias = m->actuator_biastype[i] == mjBIAS_NONE ? 0.0 : b[0] + b[1] * len + b[2] * vel;
    force[i] += bias;  // also when bias is 0: -0 + 0 is +0, as in MuJoCo
  }
  for (int i = 0; i < nu; ++i) {
    if (m->actuator_forcelimited[i])
      force[i] = clip(force[i], m->actuator_forcerange[2 * i], m->actuator_forcerange[2 * i + 1]);
  }

  // qfrc_actuator = moment' * force, skipping zero forces as mju_mulMatTVec does.
  const size_t nv = static_cast<size_t>(m->nv);
  for (int i = 0; i < nu; ++i) {
    const double f = force[i];
    if (f == 0) continue;
    const double* row = d->actuator_moment + static_cast<size_t>(i) * nv;
    for (int k = row_adr_[static_cast<size_t>(i)]; k < row_adr_[static_cast<size_t>(i) + 1]; ++k) {
      const int dof = entries_[static_cast<size_t>(k)].dof;
      d->qfrc_actuator[dof] += row[dof] * f;
    }
  }
}

}  // namespace pianola::env
