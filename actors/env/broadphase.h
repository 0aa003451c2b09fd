// pianola's contact broadphase for MuJoCo 2.2.2: the same contacts as MuJoCo's own collision
// pipeline, bit for bit, found at a fraction of the cost.
//
// Why. MuJoCo 2.2.2 culls geom pairs with body and geom bounding spheres only. In the piano scene a
// white key's sphere has a 7.6 cm radius and each hand carries 31 boxes, capsules and cylinders, so
// about 1,000 geom pairs per physics step reach the near phase while only a few touch: collision
// detection is about 60 % of a physics step (`pianola bench env` measures it).
//
// How. Every collidable geom gets a world-aligned box from its shape and pose. A sweep along one
// axis finds the pairs whose boxes overlap, skipping pairs MuJoCo would never collide (contype /
// conaffinity, same or welded-parent body, <exclude>); an oriented-box test drops most of the
// rest. The survivors are handed to MuJoCo as explicit <pair>s: the step runs on a private copy of
// the scene model compiled with a pool of placeholder pairs, set to collide explicit pairs only
// (option collision="predefined": MuJoCo's own broadphase does not run), whose first N pairs are
// rewritten each physics step with the candidates, in MuJoCo's own order and with the contact
// parameters MuJoCo would mix for them (priority, solmix, max friction/condim/margin/gap). MuJoCo
// then runs its usual near phase, constraint and solver code on them. Both tests are conservative
// (boxes grow by each geom's margin plus a slack larger than the convex solver's tolerance), so no
// touching pair is ever dropped. When a step has more candidates than the pool holds, that step
// falls back to MuJoCo's own pipeline (same result, counted in stats()).
//
// Checked by tests/actors/broadphase_test.cpp: thousands of physics steps of random play compare
// every contact field with MuJoCo's pipeline from the same state, and the trajectories bit by bit.
//
// One per simulating thread (it owns its model copy). Not thread-safe.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "actors/env/mjcf.h"
#include "common/status.h"

namespace pianola::env {

enum class Broadphase {
  kPianola,  // this file's (default)
  kMujoco,   // MuJoCo 2.2.2's own (mj_step1 as is)
};
std::string_view broadphase_name(Broadphase b);
Result<Broadphase> parse_broadphase(const std::string& name);

// Why a compiled model can't use pianola's broadphase (it has explicit <pair>s of its own, or
// overrides contact parameters globally), or nullopt if it can.
std::optional<std::string> broadphase_unsupported(const mjModel* m);

class ContactBroadphase {
 public:
  // `plain`: the model whose collision rules are reproduced (it is read, never changed, and must
  // outlive this object). `pool`: the same model compiled with extra placeholder <pair>s (their
  // number is the pool's capacity); it is copied.
  ContactBroadphase(const mjModel* plain, const mjModel* pool);
  ContactBroadphase(const ContactBroadphase&) = delete;
  ContactBroadphase& operator=(const ContactBroadphase&) = delete;

  // The model to step with: plain's copy with the pool. It has the same sizes as `plain`, so an
  // mjData made from either works with both.
  const mjModel* model() const { return model_.get(); }
  int capacity() const { return capacity_; }

  // Finds the candidate pairs at d's current geom poses (mj_kinematics must have run) and writes
  // them into model()'s pool, or switches model() to MuJoCo's own pipeline for this pass if they
  // do not fit. Physics (physics.h) calls it between mj_factorM and mj_collision.
  void prepare(const mjData* d);

  struct Stats {
    uint64_t passes = 0;      // collision passes (prepare calls)
    uint64_t candidates = 0;  // pairs handed to MuJoCo's near phase, summed over passes
    uint64_t fallbacks = 0;   // passes with more candidates than the pool: MuJoCo's own pipeline ran
    int max_candidates = 0;
  };
  const Stats& stats() const { return stats_; }

 private:
  void choose_axis(const mjData* d);
  void write_pair(int slot, int g1, int g2);
  void use_own_pipeline(bool own);

  const mjModel* plain_;
  ModelPtr model_;
  int capacity_ = 0;
  int axis_ = -1;  // sweep axis, chosen by the first pass (choose_axis)
  double slack_ = 0;

  // Collidable geoms, densely indexed.
  std::vector<int> geom_;        // dense -> geom id
  std::vector<char> actor_;      // contype != 0 (may collide with anything that accepts it)
  std::vector<char> allowed_;    // n x n: MuJoCo's filters let the pair through
  std::vector<double> half_;     // n x 3: local half extents (oriented-box test)
  std::vector<char> obb_;        // the oriented-box test applies (primitive shapes)
  std::vector<double> lo_, hi_;  // n x 3: world box of the current pass
  std::vector<int> order_;       // dense indices by lo_[axis_], kept sorted across passes
  // Geoms the sweep has passed whose boxes still reach it: the end along the sweep axis and the
  // extents along the other two, copied so the inner loop reads one contiguous array.
  struct Active {
    double hi, lo1, hi1, lo2, hi2;
    int index;
  };
  std::vector<Active> active_actors_, active_near_actors_, active_receivers_;
  std::vector<uint64_t> candidates_;  // (body1, body2, geom1, geom2) packed, sorted: MuJoCo's order
  Stats stats_;
};

}  // namespace pianola::env
