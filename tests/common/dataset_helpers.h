// Shards for the dataset tests: a real built-in song's clip and random but valid trajectories.
#pragma once

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <hdf5.h>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/dataset/dataset.h"
#include "common/music/builtin.h"
#include "common/music/trajectory.h"

namespace pianola::testing {

// Twinkle (built-in, stretch 1.25): its only clip, Shadow-sized dims, a small sorted config.
inline dataset::ShardInfo twinkle_info() {
  dataset::ShardInfo info;
  info.song = *music::find_builtin_song("twinkle");
  auto trajectory = music::make_trajectory(info.song);
  EXPECT_TRUE(trajectory.ok());
  info.clip = music::split_clips(*trajectory, info.song.song_id).front();
  info.job_id = "dagger-twinkle-0";
  info.hand = "shadow_e3m5";
  info.state_dim = kStateDim;
  info.action_dim = kActionDim;
  info.expert_job_id = "specialist-twinkle-0";
  info.expert_sha256 = std::string(64, 'c');
  info.expert_version = 7;
  info.expert_f1 = 0.8125f;
  info.config = {{"dagger.gradient_steps", "500"}, {"dagger.target_return", "120.5"}, {"seed", "3"}};
  return info;
}

// A trajectory of `steps` steps with random values that validate(): states anywhere, actions in
// [-1, 1] with the bounds themselves present, F1 in [0, 1], the return the sum of the rewards.
inline dataset::Trajectory random_trajectory(const dataset::ShardInfo& info, std::mt19937_64& rng, int steps,
                                             uint32_t round, const std::string& id) {
  std::normal_distribution<float> normal(0.f, 3.f);
  std::uniform_real_distribution<float> unit(0.f, 1.f), action(-1.f, 1.f);
  dataset::Trajectory t;
  t.id = id;
  t.seed = rng();
  t.round = round;
  t.expert_acted = round == 0;
  t.policy_version = round == 0 ? 0 : 100 + round;
  t.steps = steps;
  for (size_t i = 0; i < static_cast<size_t>(steps + 1) * info.state_dim; ++i) t.states.push_back(normal(rng));
  for (size_t i = 0; i < static_cast<size_t>(steps) * info.action_dim; ++i) {
    t.actions.push_back(i == 0 ? -1.f : i == 1 ? 1.f : action(rng));
    t.expert_actions.push_back(action(rng));
  }
  for (int i = 0; i < steps; ++i) {
    t.rewards.push_back(normal(rng));
    t.step_f1.push_back(i % 3 == 0 ? 1.f : unit(rng));
    t.episode_return += t.rewards.back();
    t.f1 += t.step_f1.back() / static_cast<float>(steps);
  }
  t.f1 = std::min(t.f1, 1.f);
  t.terminal = steps < static_cast<int>(info.clip.num_steps);
  return t;
}

// `count` trajectories: two warm-up rounds, then students; every third one shorter than the clip.
inline std::vector<dataset::Trajectory> random_trajectories(const dataset::ShardInfo& info, int count, uint64_t seed,
                                                            const std::string& prefix = "dagger-twinkle-0/c0/") {
  std::mt19937_64 rng(seed);
  std::vector<dataset::Trajectory> out;
  const int n = static_cast<int>(info.clip.num_steps);
  for (int i = 0; i < count; ++i) {
    const uint32_t round = i < 2 ? 0 : static_cast<uint32_t>(i - 1);
    out.push_back(random_trajectory(info, rng, i % 3 == 2 ? n / 2 : n, round, prefix + std::to_string(i)));
  }
  return out;
}

// Bit-exact equality of float vectors (== would call -0 and 0 equal).
inline bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

// The names in `dir` (not recursive), sorted.
inline std::vector<std::string> dir_names(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

// Writes `values` over elements [first, first + count) of the 1-D dataset `name` of an existing
// file (HDF5 C API; the chunk's checksum is recomputed, so only pianola's own checks can object).
template <class T>
void patch_1d(const std::string& path, const char* name, hsize_t first, const std::vector<T>& values, hid_t type) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
  ASSERT_GE(d, 0);
  hid_t space = H5Dget_space(d);
  const hsize_t count = values.size();
  H5Sselect_hyperslab(space, H5S_SELECT_SET, &first, nullptr, &count, nullptr);
  hid_t mem = H5Screate_simple(1, &count, nullptr);
  EXPECT_GE(H5Dwrite(d, type, mem, space, H5P_DEFAULT, values.data()), 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
}

}  // namespace pianola::testing
