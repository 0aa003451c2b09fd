#include "learner/replay.h"

#include <cmath>
#include <limits>
#include <set>

#include <gtest/gtest.h>

namespace pianola::learner {
namespace {

constexpr int kStateDim = 5, kActDim = 3, kSteps = 15;

// A hand-built trajectory: step t presses keys (7t) mod 88 and (7t + 40) mod 88, sustain on every
// third step, so neighbouring windows differ.
std::shared_ptr<const music::NoteTrajectory> make_trajectory() {
  std::vector<music::GoalStep> steps(kSteps);
  for (int t = 0; t < kSteps; ++t) {
    steps[static_cast<size_t>(t)].keys.set(static_cast<size_t>((7 * t) % 88));
    steps[static_cast<size_t>(t)].keys.set(static_cast<size_t>((7 * t + 40) % 88));
    steps[static_cast<size_t>(t)].sustain = t % 3 == 0;
  }
  return std::make_shared<const music::NoteTrajectory>(std::move(steps));
}

// Transition `id`: its reward is id, its state, next state and action are derived from id.
Transition make_transition(int id, uint32_t step, bool terminal = false) {
  Transition t;
  t.job_id = "j";
  t.actor_id = "a";
  t.episode = 1;
  t.step = step;
  t.reward = static_cast<float>(id);
  for (int i = 0; i < kStateDim; ++i) {
    t.state.push_back(static_cast<float>(id) + 0.1f * static_cast<float>(i));
    t.next_state.push_back(static_cast<float>(id) + 0.5f + 0.1f * static_cast<float>(i));
  }
  for (int i = 0; i < kActDim; ++i) t.action.push_back(-0.01f * static_cast<float>(id) + 0.2f * static_cast<float>(i));
  t.terminal = terminal;
  return t;
}

std::vector<float> window(const music::NoteTrajectory& traj, int t) {
  std::vector<float> w(music::kGoalDim);
  music::goal_window(traj, t, w);
  return w;
}

std::vector<float> row_slice(const std::vector<float>& v, int row, int dim, int from, int count) {
  const auto b = v.begin() + static_cast<std::ptrdiff_t>(row) * dim + from;
  return std::vector<float>(b, b + count);
}

TEST(ReplayBuffer, RingWrapsAtCapacity) {
  ReplayBuffer replay(4, make_trajectory(), kStateDim, kActDim);
  EXPECT_EQ(replay.obs_dim(), music::kGoalDim + kStateDim);
  for (int id = 0; id < 6; ++id) ASSERT_TRUE(replay.add(make_transition(id, static_cast<uint32_t>(id))).ok());
  EXPECT_EQ(replay.size(), 4);
  EXPECT_EQ(replay.total_added(), 6);
  std::mt19937_64 rng(7);
  Batch batch;
  std::set<int> seen;
  for (int k = 0; k < 50; ++k) {
    replay.sample(16, rng, batch);
    for (float r : batch.reward) seen.insert(static_cast<int>(r));
  }
  // 0 and 1 were overwritten by 4 and 5.
  EXPECT_EQ(seen, (std::set<int>{2, 3, 4, 5}));
}

TEST(ReplayBuffer, SampleShapes) {
  ReplayBuffer replay(100, make_trajectory(), kStateDim, kActDim);
  ASSERT_TRUE(replay.add(make_transition(3, 2)).ok());
  std::mt19937_64 rng(1);
  Batch batch;
  replay.sample(32, rng, batch);
  const size_t od = static_cast<size_t>(music::kGoalDim + kStateDim);
  EXPECT_EQ(batch.size, 32);
  EXPECT_EQ(batch.obs_dim, static_cast<int>(od));
  EXPECT_EQ(batch.act_dim, kActDim);
  EXPECT_EQ(batch.obs.size(), 32 * od);
  EXPECT_EQ(batch.next_obs.size(), 32 * od);
  EXPECT_EQ(batch.action.size(), static_cast<size_t>(32 * kActDim));
  EXPECT_EQ(batch.reward.size(), 32u);
  EXPECT_EQ(batch.not_done.size(), 32u);
  replay.sample(8, rng, batch);  // reuse shrinks
  EXPECT_EQ(batch.obs.size(), 8 * od);
}

TEST(ReplayBuffer, ObservationsRebuiltFromTrajectory) {
  auto traj = make_trajectory();
  ReplayBuffer replay(100, traj, kStateDim, kActDim);
  // One transition per step; the last step's next observation repeats the last goal.
  for (int s = 0; s < kSteps; ++s) ASSERT_TRUE(replay.add(make_transition(s, static_cast<uint32_t>(s))).ok());
  std::mt19937_64 rng(3);
  Batch batch;
  replay.sample(256, rng, batch);
  const int od = replay.obs_dim();
  std::set<int> steps_seen;
  for (int b = 0; b < batch.size; ++b) {
    const int step = static_cast<int>(batch.reward[static_cast<size_t>(b)]);  // id == step here
    steps_seen.insert(step);
    const Transition t = make_transition(step, static_cast<uint32_t>(step));
    EXPECT_EQ(row_slice(batch.obs, b, od, 0, music::kGoalDim), window(*traj, step)) << "step " << step;
    EXPECT_EQ(row_slice(batch.obs, b, od, music::kGoalDim, kStateDim), t.state);
    EXPECT_EQ(row_slice(batch.next_obs, b, od, 0, music::kGoalDim),
              window(*traj, music::observation_goal_step(step + 1, kSteps)))
        << "step " << step;
    EXPECT_EQ(row_slice(batch.next_obs, b, od, music::kGoalDim, kStateDim), t.next_state);
    EXPECT_EQ(row_slice(batch.action, b, kActDim, 0, kActDim), t.action);
    EXPECT_EQ(batch.not_done[static_cast<size_t>(b)], 1.0f);
  }
  EXPECT_TRUE(steps_seen.count(kSteps - 1)) << "the last step was never sampled";
  // The window really changes with the step, and the last step's next window is its own.
  EXPECT_NE(window(*traj, 3), window(*traj, 4));
  EXPECT_EQ(window(*traj, music::observation_goal_step(kSteps, kSteps)), window(*traj, kSteps - 1));
  EXPECT_NE(window(*traj, kSteps - 1), std::vector<float>(music::kGoalDim, 0.0f));
}

TEST(ReplayBuffer, TerminalStepHasNotDoneZero) {
  ReplayBuffer replay(10, make_trajectory(), kStateDim, kActDim);
  ASSERT_TRUE(replay.add(make_transition(1, 4, /*terminal=*/true)).ok());
  Transition truncated = make_transition(2, 14);
  truncated.truncated = true;  // a time limit: bootstraps
  ASSERT_TRUE(replay.add(truncated).ok());
  std::mt19937_64 rng(5);
  Batch batch;
  replay.sample(64, rng, batch);
  int terminals = 0;
  for (int b = 0; b < batch.size; ++b) {
    const bool terminal = batch.reward[static_cast<size_t>(b)] == 1.0f;
    EXPECT_EQ(batch.not_done[static_cast<size_t>(b)], terminal ? 0.0f : 1.0f);
    terminals += terminal;
  }
  EXPECT_GT(terminals, 0);
  EXPECT_LT(terminals, 64);
}

TEST(ReplayBuffer, RefusesBadTransitionsSayingWhat) {
  ReplayBuffer replay(10, make_trajectory(), kStateDim, kActDim);
  auto expect_refused = [&](const Transition& t, const std::string& needle) {
    const Status st = replay.add(t);
    EXPECT_FALSE(st.ok());
    EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(st.message().find(needle), std::string::npos) << st.message();
  };
  Transition t = make_transition(0, 0);
  t.state.pop_back();
  expect_refused(t, "state has 4 floats, expected 5");
  t = make_transition(0, 0);
  t.next_state.push_back(0);
  expect_refused(t, "next_state has 6 floats, expected 5");
  t = make_transition(0, 0);
  t.action.clear();
  expect_refused(t, "action has 0 floats, expected 3");
  expect_refused(make_transition(0, kSteps), "step 15 is past the clip's 15 steps");
  t = make_transition(0, 0);
  t.state[2] = std::numeric_limits<float>::quiet_NaN();
  expect_refused(t, "state has a non-finite value");
  t = make_transition(0, 0);
  t.next_state[0] = std::numeric_limits<float>::infinity();
  expect_refused(t, "next_state has a non-finite value");
  t = make_transition(0, 0);
  t.action[1] = -std::numeric_limits<float>::infinity();
  expect_refused(t, "action has a non-finite value");
  t = make_transition(0, 0);
  t.reward = std::numeric_limits<float>::quiet_NaN();
  expect_refused(t, "reward is not finite");
  EXPECT_EQ(replay.size(), 0);
  EXPECT_EQ(replay.total_added(), 0);
  // The message says where the transition came from.
  t = make_transition(0, 99);
  EXPECT_NE(replay.add(t).message().find("actor 'a'"), std::string::npos);
}

}  // namespace
}  // namespace pianola::learner
