// Seeded random training batches for the DroQ tests: obs, next obs, actions and rewards uniform in
// [-1, 1], drawn from `rng` in that order; not_done[i] = not_done(i) (no draws).
#pragma once

#include <functional>
#include <random>

#include "learner/replay.h"

namespace pianola::learner::testing {

inline Batch random_batch(int size, int obs_dim, int act_dim, std::mt19937_64& rng,
                          const std::function<float(int)>& not_done) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Batch b;
  b.size = size;
  b.obs_dim = obs_dim;
  b.act_dim = act_dim;
  for (int i = 0; i < size * obs_dim; ++i) b.obs.push_back(u(rng));
  for (int i = 0; i < size * obs_dim; ++i) b.next_obs.push_back(u(rng));
  for (int i = 0; i < size * act_dim; ++i) b.action.push_back(u(rng));
  for (int i = 0; i < size; ++i) b.reward.push_back(u(rng));
  for (int i = 0; i < size; ++i) b.not_done.push_back(not_done(i));
  return b;
}

}  // namespace pianola::learner::testing
