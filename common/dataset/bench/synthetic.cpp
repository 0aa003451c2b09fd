#include "common/dataset/bench/synthetic.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "common/music/builtin.h"
#include "common/music/trajectory.h"

namespace pianola::dataset {
namespace {

constexpr int kKeys = 88, kFingertips = 30, kJoints = 46;  // Shadow: 88 + 1 + 30 + 46 = 165
constexpr float kKeyTravel = 0.0698f;                      // 4 degrees, in radians

Song synthetic_song(int steps) {
  std::mt19937_64 rng(7);
  Song song;
  const double seconds = (steps + 20) * 0.05 / 1.25;
  int pitch = 64;
  for (double t = 0; t < seconds; t += 0.25) {
    pitch = std::clamp(pitch + static_cast<int>(rng() % 7) - 3, 55, 84);
    song.notes.push_back(Note{static_cast<uint8_t>(pitch), 80, t, t + 0.22});
    if (static_cast<int>(t * 4) % 8 == 0) song.notes.push_back(Note{static_cast<uint8_t>(pitch - 19), 70, t, t + 1.9});
  }
  song.sustain = {SustainEvent{0.0, 127}, SustainEvent{seconds / 2, 0}};
  song.title = "synthetic";
  song.source = "bench:synthetic";
  song.stretch = 1.25;
  song.song_id = music::song_content_id(song);
  return song;
}

// The state of one simulated hand pair, advanced step by step.
struct Rollout {
  std::mt19937_64 rng;
  std::normal_distribution<float> noise{0.f, 1.f};
  std::uniform_real_distribution<float> unit{0.f, 1.f};
  std::vector<int> press_left = std::vector<int>(kKeys, 0);
  std::vector<float> state = std::vector<float>(kStateDim, 0.f), velocity = std::vector<float>(kJoints, 0.f);
  std::vector<float> action = std::vector<float>(kActionDim, 0.f);
  float sustain = 0;

  explicit Rollout(uint64_t seed) : rng(seed) {
    for (int i = 0; i < kFingertips; ++i) state[kKeys + 1 + i] = i % 3 == 2 ? 0.12f : 0.4f * noise(rng);
    for (int i = 0; i < kJoints; ++i) state[kKeys + 1 + kFingertips + i] = 0.3f * noise(rng);
  }

  void step_keys() {
    for (int k = 0; k < kKeys; ++k) {
      if (press_left[k] == 0 && unit(rng) < 0.004f) press_left[k] = 2 + static_cast<int>(rng() % 5);
      if (press_left[k] > 0) {
        --press_left[k];
        state[k] = kKeyTravel * std::min(1.f, 0.5f + 0.5f * unit(rng));
      } else {
        state[k] = 0;
      }
    }
    if (unit(rng) < 0.02f) sustain = 1 - sustain;
    state[kKeys] = sustain;
  }

  void step_body() {
    for (int i = 0; i < kFingertips; ++i) state[kKeys + 1 + i] += 0.002f * noise(rng);
    for (int i = 0; i < kJoints; ++i) {
      float& v = velocity[i];
      v = 0.9f * v + 0.01f * noise(rng);
      float& q = state[kKeys + 1 + kFingertips + i];
      q = std::clamp(q + v, -1.5f, 1.5f);
    }
    for (float& a : action) a = std::clamp(0.95f * a + 0.05f * noise(rng), -1.f, 1.f);
  }
};

Trajectory one_trajectory(int steps, uint64_t seed, uint32_t round) {
  Rollout r(seed);
  Trajectory t;
  t.seed = seed;
  t.round = round;
  t.expert_acted = round == 0;
  t.policy_version = round == 0 ? 0 : 10 * round;
  t.steps = steps;
  for (int s = 0; s < steps; ++s) {
    t.states.insert(t.states.end(), r.state.begin(), r.state.end());
    r.step_body();
    t.actions.insert(t.actions.end(), r.action.begin(), r.action.end());
    for (float a : r.action)
      t.expert_actions.push_back(t.expert_acted ? a : std::clamp(a + 0.05f * r.noise(r.rng), -1.f, 1.f));
    r.step_keys();
    const float f1 = r.unit(r.rng) < 0.6f ? 1.f : std::clamp(0.7f + 0.2f * r.noise(r.rng), 0.f, 1.f);
    t.step_f1.push_back(f1);
    t.rewards.push_back(0.5f * f1 + 0.1f * r.noise(r.rng));
    t.episode_return += t.rewards.back();
    t.f1 += f1 / static_cast<float>(steps);
  }
  t.states.insert(t.states.end(), r.state.begin(), r.state.end());
  t.f1 = std::min(t.f1, 1.f);
  return t;
}

}  // namespace

ShardInfo synthetic_info(int steps) {
  ShardInfo info;
  info.song = synthetic_song(steps);
  auto trajectory = music::make_trajectory(info.song);
  PIANOLA_CHECK(trajectory.ok() && trajectory->num_steps() >= steps, "the synthetic song is too short");
  info.clip = music::split_clips(*trajectory, info.song.song_id, steps).front();
  info.job_id = "bench-dagger";
  info.hand = "shadow_e3m5";
  info.state_dim = kStateDim;
  info.action_dim = kActionDim;
  info.expert_job_id = "bench-specialist";
  info.expert_sha256 = std::string(64, 'a');
  info.expert_version = 42;
  info.expert_f1 = 0.9f;
  for (int i = 0; i < 20; ++i) info.config.emplace_back("dagger.key" + std::to_string(10 + i), std::to_string(i));
  return info;
}

std::vector<Trajectory> synthetic_trajectories(const ShardInfo& info, int count, int steps, uint64_t seed) {
  std::vector<Trajectory> out;
  for (int i = 0; i < count; ++i) {
    const uint32_t round = i < 5 ? 0 : static_cast<uint32_t>(i - 4);
    out.push_back(one_trajectory(steps, seed * 1000 + static_cast<uint64_t>(i), round));
    out.back().id = info.job_id + "/collector-0/" + std::to_string(i);
  }
  return out;
}

}  // namespace pianola::dataset
