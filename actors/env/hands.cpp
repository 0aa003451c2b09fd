#include "actors/env/hands.h"

#include <cmath>

namespace pianola::env {

std::vector<HandSpec> hand_registry() {
  return {
      {"shadow_e3m5",
       "Shadow Hand E3M5 (RoboPianist reduced: 19 actuators incl. forearm tx/ty, 23 joints), primitives only", 19, 23,
       build_shadow_e3m5},
  };
}

std::optional<HandSpec> find_hand(const std::string& name) {
  for (auto& spec : hand_registry()) {
    if (spec.name == name) return spec;
  }
  return std::nullopt;
}

Status check_placement(const HandPlacement& p) {
  for (double v : p.pos) {
    if (!std::isfinite(v)) return invalid_argument("hand placement: position has a non-finite coordinate");
  }
  double norm2 = 0;
  for (double v : p.quat) {
    if (!std::isfinite(v)) return invalid_argument("hand placement: quaternion has a non-finite component");
    norm2 += v * v;
  }
  if (norm2 < 1e-12) return invalid_argument("hand placement: quaternion is zero (give w x y z of a rotation)");
  const double lo = p.tx_range[0], hi = p.tx_range[1];
  if (!std::isfinite(lo) || !std::isfinite(hi)) {
    return invalid_argument("hand placement: forearm_tx range has a non-finite bound");
  }
  if (!(lo < hi)) {
    return invalid_argument("hand placement: forearm_tx range [" + num(lo) + ", " + num(hi) +
                            "] is empty (need lo < hi; it is [-half_width - y0, half_width - y0])");
  }
  if (lo > 0 || hi < 0) {
    return invalid_argument("hand placement: forearm_tx range [" + num(lo) + ", " + num(hi) +
                            "] does not contain 0, the start position (is the hand's y outside the keyboard?)");
  }
  return Status::success();
}

}  // namespace pianola::env
