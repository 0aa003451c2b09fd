#include "actors/env/broadphase.h"

#include <algorithm>
#include <cmath>

namespace pianola::env {
namespace {

constexpr double kInfinite = 1e30;

bool is_primitive(int type) {
  return type == mjGEOM_SPHERE || type == mjGEOM_CAPSULE || type == mjGEOM_CYLINDER || type == mjGEOM_BOX ||
         type == mjGEOM_ELLIPSOID;
}

// Half extents of a primitive's tight box in its own frame.
void local_half(int type, const double* size, double h[3]) {
  switch (type) {
    case mjGEOM_SPHERE:
      h[0] = h[1] = h[2] = size[0];
      break;
    case mjGEOM_CAPSULE:
      h[0] = h[1] = size[0];
      h[2] = size[0] + size[1];
      break;
    case mjGEOM_CYLINDER:
      h[0] = h[1] = size[0];
      h[2] = size[1];
      break;
    default:  // box, ellipsoid
      h[0] = size[0], h[1] = size[1], h[2] = size[2];
  }
}

// Half extents of a geom's world-aligned box. xmat is row-major: column j is local axis j.
void world_half(const mjModel* m, int g, const double* R, double h[3]) {
  const double* s = m->geom_size + 3 * g;
  switch (m->geom_type[g]) {
    case mjGEOM_SPHERE:
      h[0] = h[1] = h[2] = s[0];
      return;
    case mjGEOM_CAPSULE:
      for (int i = 0; i < 3; ++i) h[i] = s[0] + s[1] * std::abs(R[3 * i + 2]);
      return;
    case mjGEOM_CYLINDER:
      for (int i = 0; i < 3; ++i) {
        const double a = std::abs(R[3 * i + 2]);
        h[i] = s[1] * a + s[0] * std::sqrt(std::max(0.0, 1.0 - a * a));
      }
      return;
    case mjGEOM_BOX:
      for (int i = 0; i < 3; ++i)
        h[i] = std::abs(R[3 * i]) * s[0] + std::abs(R[3 * i + 1]) * s[1] + std::abs(R[3 * i + 2]) * s[2];
      return;
    case mjGEOM_ELLIPSOID:
      for (int i = 0; i < 3; ++i) {
        const double a = R[3 * i] * s[0], b = R[3 * i + 1] * s[1], c = R[3 * i + 2] * s[2];
        h[i] = std::sqrt(a * a + b * b + c * c);
      }
      return;
    case mjGEOM_MESH:
      h[0] = h[1] = h[2] = m->geom_rbound[g];
      return;
    default:  // plane, height field: unbounded as far as this broadphase is concerned
      h[0] = h[1] = h[2] = kInfinite;
  }
}

// Separating-axis test of two oriented boxes (15 axes); true if they are more than `margin` apart
// along one of them. a, b: half extents; A, B: row-major rotations; t: centre of B minus centre of A.
bool boxes_separated(const double a[3], const double* A, const double b[3], const double* B, const double t[3],
                     double margin) {
  double R[3][3], AR[3][3], T[3];
  for (int i = 0; i < 3; ++i) {
    T[i] = t[0] * A[i] + t[1] * A[3 + i] + t[2] * A[6 + i];
    for (int j = 0; j < 3; ++j) {
      R[i][j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
      AR[i][j] = std::abs(R[i][j]) + 1e-9;  // keeps near-parallel edge axes conservative
    }
  }
  for (int i = 0; i < 3; ++i) {
    const double rb = b[0] * AR[i][0] + b[1] * AR[i][1] + b[2] * AR[i][2];
    if (std::abs(T[i]) > a[i] + rb + margin) return true;
  }
  for (int j = 0; j < 3; ++j) {
    const double ra = a[0] * AR[0][j] + a[1] * AR[1][j] + a[2] * AR[2][j];
    const double tj = T[0] * R[0][j] + T[1] * R[1][j] + T[2] * R[2][j];
    if (std::abs(tj) > ra + b[j] + margin) return true;
  }
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = a[i1] * AR[i2][j] + a[i2] * AR[i1][j];
      const double rb = b[j1] * AR[i][j2] + b[j2] * AR[i][j1];
      if (std::abs(T[i2] * R[i1][j] - T[i1] * R[i2][j]) > ra + rb + margin) return true;
    }
  }
  return false;
}

// MuJoCo's body-pair signature (mjModel::exclude_signature): (body1 + 1) << 16 + body2 + 1.
int signature(int b1, int b2) { return ((std::min(b1, b2) + 1) << 16) + std::max(b1, b2) + 1; }

}  // namespace

std::string_view broadphase_name(Broadphase b) { return b == Broadphase::kPianola ? "pianola" : "mujoco"; }

Result<Broadphase> parse_broadphase(const std::string& name) {
  if (name == "pianola") return Broadphase::kPianola;
  if (name == "mujoco") return Broadphase::kMujoco;
  return invalid_argument("unknown broadphase '" + name + "' (known: pianola, mujoco)");
}

std::optional<std::string> broadphase_unsupported(const mjModel* m) {
  if (m->npair > 0) return "the model defines " + std::to_string(m->npair) + " explicit <pair>s of its own";
  if (m->opt.enableflags & mjENBL_OVERRIDE) return std::string("the model overrides contact parameters globally");
  if (m->opt.collision == mjCOL_PAIR)
    return std::string("the model collides explicit <pair>s only (option collision=\"predefined\")");
  if (m->nbody >= (1 << 15) || m->ngeom >= (1 << 16)) return std::string("the model has too many bodies or geoms");
  return std::nullopt;
}

ContactBroadphase::ContactBroadphase(const mjModel* plain, const mjModel* pool) : plain_(plain) {
  PIANOLA_CHECK(plain != nullptr && pool != nullptr);
  PIANOLA_CHECK(!broadphase_unsupported(plain).has_value(), "broadphase_unsupported() must be checked first");
  PIANOLA_CHECK(pool->ngeom == plain->ngeom && pool->nbody == plain->nbody && pool->nq == plain->nq &&
                    pool->nv == plain->nv && pool->nu == plain->nu,
                "the pool model must be the plain model plus placeholder pairs");
  model_.reset(mj_copyModel(nullptr, pool));
  PIANOLA_CHECK(model_ != nullptr);
  capacity_ = pool->npair;
  model_->npair = 0;

  const mjModel* m = plain_;
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_contype[g] == 0 && m->geom_conaffinity[g] == 0) continue;
    geom_.push_back(g);
    actor_.push_back(m->geom_contype[g] != 0);
  }
  const size_t n = geom_.size();
  allowed_.assign(n * n, 0);
  const bool filter_parent = !(m->opt.disableflags & mjDSBL_FILTERPARENT);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      const int g1 = geom_[i], g2 = geom_[j];
      // The rules of MuJoCo's own filter: bitmasks, same weld body, welded parent, <exclude>.
      if (!(m->geom_contype[g1] & m->geom_conaffinity[g2]) && !(m->geom_contype[g2] & m->geom_conaffinity[g1]))
        continue;
      const int w1 = m->body_weldid[m->geom_bodyid[g1]], w2 = m->body_weldid[m->geom_bodyid[g2]];
      if (w1 == w2) continue;
      if (filter_parent && w1 != 0 && w2 != 0 &&
          (w1 == m->body_weldid[m->body_parentid[w2]] || w2 == m->body_weldid[m->body_parentid[w1]]))
        continue;
      const int sig = signature(m->geom_bodyid[g1], m->geom_bodyid[g2]);
      if (std::find(m->exclude_signature, m->exclude_signature + m->nexclude, sig) !=
          m->exclude_signature + m->nexclude)
        continue;
      allowed_[i * n + j] = allowed_[j * n + i] = 1;
    }
  }
  half_.resize(3 * n);
  obb_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const int g = geom_[i];
    obb_[i] = is_primitive(m->geom_type[g]);
    if (obb_[i]) local_half(m->geom_type[g], m->geom_size + 3 * g, &half_[3 * i]);
  }
  lo_.resize(3 * n);
  hi_.resize(3 * n);
  order_.resize(n);
  for (size_t i = 0; i < n; ++i) order_[i] = static_cast<int>(i);
  // Ten times the convex solver's tolerance plus 10 um: a pair this close is always tested.
  slack_ = 1e-5 + 10 * m->opt.mpr_tolerance;
  use_own_pipeline(false);
}

void ContactBroadphase::use_own_pipeline(bool own) {
  // Explicit pairs only: MuJoCo's own broadphase (bounding boxes of every body, sorted and swept:
  // about 5 % of a physics step here) is skipped, and the pool's pairs are collided in pool order.
  model_->opt.collision = own ? plain_->opt.collision : mjCOL_PAIR;
}

void ContactBroadphase::choose_axis(const mjData* d) {
  // The axis along which the collidable geoms' centres spread most in the first pass's pose (an
  // env's reset pose: the keyboard's length for the piano scene); it stays for good.
  const double n = static_cast<double>(geom_.size());
  double best = -1;
  for (int axis = 0; axis < 3; ++axis) {
    double sum = 0, sum2 = 0;
    for (int g : geom_) {
      const double x = d->geom_xpos[3 * g + axis];
      sum += x, sum2 += x * x;
    }
    const double var = sum2 / n - (sum / n) * (sum / n);
    if (var > best) best = var, axis_ = axis;
  }
}

void ContactBroadphase::prepare(const mjData* d) {
  const mjModel* m = plain_;
  ++stats_.passes;
  if ((m->opt.disableflags & (mjDSBL_CONSTRAINT | mjDSBL_CONTACT)) || geom_.empty()) {
    model_->npair = 0;
    return;
  }
  const size_t n = geom_.size();
  if (axis_ < 0) choose_axis(d);
  for (size_t i = 0; i < n; ++i) {
    const int g = geom_[i];
    double h[3];
    world_half(m, g, d->geom_xmat + 9 * g, h);
    const double grow = m->geom_margin[g] + slack_;
    for (int k = 0; k < 3; ++k) {
      lo_[3 * i + k] = d->geom_xpos[3 * g + k] - h[k] - grow;
      hi_[3 * i + k] = d->geom_xpos[3 * g + k] + h[k] + grow;
    }
  }
  // Insertion sort: the order barely changes between physics steps.
  const int ax = axis_, ax1 = (axis_ + 1) % 3, ax2 = (axis_ + 2) % 3;
  for (size_t i = 1; i < n; ++i) {
    const int v = order_[i];
    const double key = lo_[3 * v + ax];
    size_t j = i;
    while (j > 0 && lo_[3 * order_[j - 1] + ax] > key) {
      order_[j] = order_[j - 1];
      --j;
    }
    order_[j] = v;
  }

  candidates_.clear();
  active_actors_.clear();
  active_near_actors_.clear();
  active_receivers_.clear();
  auto entry = [&](int i) {
    const double* l = &lo_[3 * static_cast<size_t>(i)];
    const double* h = &hi_[3 * static_cast<size_t>(i)];
    return Active{h[ax], l[ax1], h[ax1], l[ax2], h[ax2], i};
  };
  auto test_against = [&](std::vector<Active>& active, const Active& a) {
    const int i = a.index;
    const double x = lo_[3 * static_cast<size_t>(i) + ax];
    const char* allowed = &allowed_[static_cast<size_t>(i) * n];
    for (size_t k = 0; k < active.size();) {
      const Active& b = active[k];
      if (b.hi < x) {  // behind the sweep for good
        active[k] = active.back();
        active.pop_back();
        continue;
      }
      ++k;
      // Evaluated whole, without branches: each comparison alone is unpredictable, their
      // conjunction is mostly false.
      const unsigned overlap = static_cast<unsigned>(a.lo1 <= b.hi1) & static_cast<unsigned>(b.lo1 <= a.hi1) &
                               static_cast<unsigned>(a.lo2 <= b.hi2) & static_cast<unsigned>(b.lo2 <= a.hi2) &
                               static_cast<unsigned>(allowed[b.index]);
      if (overlap == 0) continue;
      const int j = b.index;
      int g1 = geom_[static_cast<size_t>(i)], g2 = geom_[static_cast<size_t>(j)];
      if (obb_[static_cast<size_t>(i)] && obb_[static_cast<size_t>(j)]) {
        const double t[3] = {d->geom_xpos[3 * g2] - d->geom_xpos[3 * g1],
                             d->geom_xpos[3 * g2 + 1] - d->geom_xpos[3 * g1 + 1],
                             d->geom_xpos[3 * g2 + 2] - d->geom_xpos[3 * g1 + 2]};
        const double margin = m->geom_margin[g1] + m->geom_margin[g2] + 2 * slack_;
        if (boxes_separated(&half_[3 * static_cast<size_t>(i)], d->geom_xmat + 9 * g1,
                            &half_[3 * static_cast<size_t>(j)], d->geom_xmat + 9 * g2, t, margin))
          continue;
      }
      // MuJoCo's order: body pairs by signature, then the first body's geoms, then the second's.
      int b1 = m->geom_bodyid[g1], b2 = m->geom_bodyid[g2];
      if (b1 > b2) std::swap(b1, b2), std::swap(g1, g2);
      candidates_.push_back(static_cast<uint64_t>(b1) << 48 | static_cast<uint64_t>(b2) << 32 |
                            static_cast<uint64_t>(g1) << 16 | static_cast<uint64_t>(g2));
    }
  };
  // Receivers only meet actors that reach into the receivers' joint box (the keyboard, here):
  // they sweep against that subset, and an actor outside it skips the receivers.
  double rlo[3] = {kInfinite, kInfinite, kInfinite}, rhi[3] = {-kInfinite, -kInfinite, -kInfinite};
  for (size_t i = 0; i < n; ++i) {
    if (actor_[i]) continue;
    for (int k = 0; k < 3; ++k) rlo[k] = std::min(rlo[k], lo_[3 * i + k]), rhi[k] = std::max(rhi[k], hi_[3 * i + k]);
  }
  for (int i : order_) {
    const size_t u = static_cast<size_t>(i);
    const Active a = entry(i);
    if (actor_[u]) {
      test_against(active_actors_, a);
      active_actors_.push_back(a);
      const bool near = lo_[3 * u] <= rhi[0] && hi_[3 * u] >= rlo[0] && lo_[3 * u + 1] <= rhi[1] &&
                        hi_[3 * u + 1] >= rlo[1] && lo_[3 * u + 2] <= rhi[2] && hi_[3 * u + 2] >= rlo[2];
      if (near) {
        test_against(active_receivers_, a);
        active_near_actors_.push_back(a);
      }
    } else {
      test_against(active_near_actors_, a);
      active_receivers_.push_back(a);
    }
  }
  std::sort(candidates_.begin(), candidates_.end());

  const int count = static_cast<int>(candidates_.size());
  stats_.candidates += static_cast<uint64_t>(count);
  stats_.max_candidates = std::max(stats_.max_candidates, count);
  if (count > capacity_) {
    ++stats_.fallbacks;
    use_own_pipeline(true);
    model_->npair = 0;
    return;
  }
  use_own_pipeline(false);
  for (int k = 0; k < count; ++k) {
    const uint64_t c = candidates_[static_cast<size_t>(k)];
    write_pair(k, static_cast<int>((c >> 16) & 0xFFFF), static_cast<int>(c & 0xFFFF));
  }
  model_->npair = count;
}

void ContactBroadphase::write_pair(int k, int g1, int g2) {
  // The parameters MuJoCo 2.2.2 gives a contact between two geoms that no <pair> names.
  const mjModel* p = plain_;
  mjModel* m = model_.get();
  m->pair_geom1[k] = g1;
  m->pair_geom2[k] = g2;
  m->pair_signature[k] = signature(p->geom_bodyid[g1], p->geom_bodyid[g2]);
  m->pair_margin[k] = std::max(p->geom_margin[g1], p->geom_margin[g2]);
  m->pair_gap[k] = std::max(p->geom_gap[g1], p->geom_gap[g2]);
  double* solref = m->pair_solref + mjNREF * k;
  double* solimp = m->pair_solimp + mjNIMP * k;
  double friction[3];
  if (p->geom_priority[g1] != p->geom_priority[g2]) {
    // The higher priority geom's parameters, unmixed.
    const int g = p->geom_priority[g1] > p->geom_priority[g2] ? g1 : g2;
    m->pair_dim[k] = p->geom_condim[g];
    std::copy_n(p->geom_solref + mjNREF * g, mjNREF, solref);
    std::copy_n(p->geom_solimp + mjNIMP * g, mjNIMP, solimp);
    std::copy_n(p->geom_friction + 3 * g, 3, friction);
  } else {
    m->pair_dim[k] = std::max(p->geom_condim[g1], p->geom_condim[g2]);
    const double s1 = p->geom_solmix[g1], s2 = p->geom_solmix[g2];
    double mix;
    if (s1 >= mjMINVAL && s2 >= mjMINVAL) {
      mix = s1 / (s1 + s2);
    } else if (s1 < mjMINVAL && s2 < mjMINVAL) {
      mix = 0.5;
    } else {
      mix = s1 < mjMINVAL ? 0.0 : 1.0;
    }
    const double* r1 = p->geom_solref + mjNREF * g1;
    const double* r2 = p->geom_solref + mjNREF * g2;
    for (int i = 0; i < mjNREF; ++i)
      solref[i] = (r1[0] > 0 && r2[0] > 0) ? mix * r1[i] + (1 - mix) * r2[i] : std::min(r1[i], r2[i]);
    for (int i = 0; i < mjNIMP; ++i)
      solimp[i] = mix * p->geom_solimp[mjNIMP * g1 + i] + (1 - mix) * p->geom_solimp[mjNIMP * g2 + i];
    for (int i = 0; i < 3; ++i) friction[i] = std::max(p->geom_friction[3 * g1 + i], p->geom_friction[3 * g2 + i]);
  }
  double* f = m->pair_friction + 5 * k;
  f[0] = f[1] = friction[0];  // two tangential directions
  f[2] = friction[1];         // torsional
  f[3] = f[4] = friction[2];  // rolling
}

}  // namespace pianola::env
