#include "learner/replay.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <span>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/sha256.h"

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

// ---- the replay file (save, load) -------------------------------------------------------------

namespace fs = std::filesystem;

// A fresh directory for the test's files, removed at the end.
class ReplayFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("pianola-replay-" + std::to_string(getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name = "replay.bin") const { return (dir_ / name).string(); }

  static std::vector<char> read_all(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void write_all(const std::string& p, const std::vector<char>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  // A buffer of capacity 7 that took 10 transitions (wrapped: next index 3), one of them terminal.
  static std::unique_ptr<ReplayBuffer> wrapped(std::shared_ptr<const music::NoteTrajectory> traj) {
    auto r = std::make_unique<ReplayBuffer>(7, std::move(traj), kStateDim, kActDim);
    for (int id = 0; id < 10; ++id)
      EXPECT_TRUE(r->add(make_transition(id, static_cast<uint32_t>(id % kSteps), id == 8)).ok());
    return r;
  }
  static void expect_error(const Status& st, ErrorCode code, const std::string& path, const std::string& needle) {
    EXPECT_EQ(st.code(), code) << st.message();
    EXPECT_NE(st.message().find(path), std::string::npos) << st.message();
    EXPECT_NE(st.message().find(needle), std::string::npos) << st.message();
  }

  fs::path dir_;
};

void expect_same_batches(const ReplayBuffer& a, const ReplayBuffer& b, uint64_t seed) {
  std::mt19937_64 ra(seed), rb(seed);
  Batch ba, bb;
  for (int k = 0; k < 20; ++k) {
    a.sample(16, ra, ba);
    b.sample(16, rb, bb);
    ASSERT_EQ(ba.obs, bb.obs);
    ASSERT_EQ(ba.next_obs, bb.next_obs);
    ASSERT_EQ(ba.action, bb.action);
    ASSERT_EQ(ba.reward, bb.reward);
    ASSERT_EQ(ba.not_done, bb.not_done);
  }
}

TEST_F(ReplayFile, RoundTripOfAWrappedRingSamplesTheSameAndKeepsAdding) {
  auto traj = make_trajectory();
  auto saved = wrapped(traj);
  ASSERT_TRUE(saved->save(path()).ok());
  EXPECT_EQ(fs::file_size(path()), 104u + 7u * (4u * (2 * kStateDim + kActDim + 2) + 1));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1) << "a temporary was left";

  ReplayBuffer loaded(7, traj, kStateDim, kActDim);
  ASSERT_TRUE(loaded.add(make_transition(99, 1)).ok());  // replaced by the load
  const Status st = loaded.load(path());
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(loaded.size(), 7);
  EXPECT_EQ(loaded.total_added(), 10);
  expect_same_batches(*saved, loaded, 11);
  std::set<int> seen;
  std::mt19937_64 rng(3);
  Batch batch;
  for (int k = 0; k < 20; ++k) {
    loaded.sample(16, rng, batch);
    for (float r : batch.reward) seen.insert(static_cast<int>(r));
  }
  EXPECT_EQ(seen, (std::set<int>{3, 4, 5, 6, 7, 8, 9}));

  // The next index came back too: the next add overwrites the same slot in both.
  ASSERT_TRUE(saved->add(make_transition(50, 2)).ok());
  ASSERT_TRUE(loaded.add(make_transition(50, 2)).ok());
  expect_same_batches(*saved, loaded, 12);
}

TEST_F(ReplayFile, RoundTripOfAPartlyFilledAndOfAnEmptyBuffer) {
  auto traj = make_trajectory();
  ReplayBuffer partial(100, traj, kStateDim, kActDim), empty(100, traj, kStateDim, kActDim);
  for (int id = 0; id < 5; ++id) ASSERT_TRUE(partial.add(make_transition(id, static_cast<uint32_t>(id))).ok());
  ASSERT_TRUE(partial.save(path("partial.bin")).ok());
  ASSERT_TRUE(empty.save(path("empty.bin")).ok());
  EXPECT_EQ(fs::file_size(path("empty.bin")), 104u);

  ReplayBuffer a(100, traj, kStateDim, kActDim), b(100, traj, kStateDim, kActDim);
  ASSERT_TRUE(a.load(path("partial.bin")).ok());
  EXPECT_EQ(a.size(), 5);
  expect_same_batches(partial, a, 5);
  ASSERT_TRUE(b.add(make_transition(1, 1)).ok());
  ASSERT_TRUE(b.load(path("empty.bin")).ok());
  EXPECT_EQ(b.size(), 0);
  EXPECT_EQ(b.total_added(), 0);
}

TEST_F(ReplayFile, AnyCorruptByteIsAnErrorNamingTheFileAndTheBufferIsUnchanged) {
  auto traj = make_trajectory();
  ASSERT_TRUE(wrapped(traj)->save(path()).ok());
  const std::vector<char> good = read_all(path());
  ReplayBuffer target(7, traj, kStateDim, kActDim);
  ASSERT_TRUE(target.add(make_transition(42, 1)).ok());
  // Every byte of the header and a sample of the payload: each flip is refused.
  for (size_t at = 0; at < good.size(); at += at < 104 ? 1 : 37) {
    std::vector<char> bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    write_all(path("bad.bin"), bad);
    const Status st = target.load(path("bad.bin"));
    ASSERT_FALSE(st.ok()) << "a flip at byte " << at << " was accepted";
    EXPECT_NE(st.message().find(path("bad.bin")), std::string::npos) << st.message();
  }
  EXPECT_EQ(target.size(), 1);
  EXPECT_EQ(target.total_added(), 1);
  // A payload byte fails the hash, and says so.
  std::vector<char> bad = good;
  bad[200] = static_cast<char>(bad[200] ^ 1);
  write_all(path("bad.bin"), bad);
  expect_error(target.load(path("bad.bin")), ErrorCode::kCorrupt, path("bad.bin"), "does not match its SHA-256");
  bad = good;
  bad[0] = 'X';
  write_all(path("bad.bin"), bad);
  expect_error(target.load(path("bad.bin")), ErrorCode::kCorrupt, path("bad.bin"), "bad magic at byte 0");
}

TEST_F(ReplayFile, AStepPastTheClipIsRefusedEvenWithAMatchingHash) {
  auto traj = make_trajectory();
  ASSERT_TRUE(wrapped(traj)->save(path()).ok());
  std::vector<char> bytes = read_all(path());
  const size_t steps_at = 104 + 7 * 4 * (2 * kStateDim + kActDim + 1);  // slot 0's step
  const uint32_t step = kSteps;
  std::memcpy(bytes.data() + steps_at + 4, &step, sizeof step);  // slot 1
  auto u8 = [&](size_t from, size_t n) {
    return std::span<const uint8_t>(reinterpret_cast<uint8_t*>(&bytes[from]), n);
  };
  Sha256 sha;
  sha.update(u8(0, 72));
  sha.update(u8(104, bytes.size() - 104));
  const auto digest = sha.finish();
  std::memcpy(bytes.data() + 72, digest.data(), digest.size());
  write_all(path(), bytes);
  ReplayBuffer target(7, traj, kStateDim, kActDim);
  expect_error(target.load(path()), ErrorCode::kCorrupt, path(),
               "slot 1 has step 15 (byte " + std::to_string(steps_at + 4) + "), past the clip's 15 steps");
}

TEST_F(ReplayFile, TruncatedOrLongerFilesAreErrors) {
  auto traj = make_trajectory();
  ASSERT_TRUE(wrapped(traj)->save(path()).ok());
  const std::vector<char> good = read_all(path());
  ReplayBuffer target(7, traj, kStateDim, kActDim);
  for (size_t len : {size_t{0}, size_t{50}, size_t{103}, size_t{104}, good.size() / 2, good.size() - 1}) {
    write_all(path("short.bin"), std::vector<char>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(len)));
    expect_error(target.load(path("short.bin")), ErrorCode::kCorrupt, path("short.bin"),
                 "truncated at byte " + std::to_string(len));
  }
  std::vector<char> longer = good;
  longer.push_back(0);
  write_all(path("long.bin"), longer);
  expect_error(target.load(path("long.bin")), ErrorCode::kCorrupt, path("long.bin"), "1 trailing bytes");
  expect_error(target.load(path("missing.bin")), ErrorCode::kNotFound, path("missing.bin"), "does not exist");
  EXPECT_EQ(target.size(), 0);
}

TEST_F(ReplayFile, AnotherJobsShapeIsRefusedSayingWhich) {
  auto traj = make_trajectory();
  ASSERT_TRUE(wrapped(traj)->save(path()).ok());
  ReplayBuffer wider(7, traj, kStateDim + 1, kActDim), other_act(7, traj, kStateDim, kActDim + 2),
      bigger(8, traj, kStateDim, kActDim);
  expect_error(wider.load(path()), ErrorCode::kInvalidArgument, path(), "state_dim 5 and act_dim 3");
  expect_error(other_act.load(path()), ErrorCode::kInvalidArgument, path(), "the buffer's are 5 and 5");
  expect_error(bigger.load(path()), ErrorCode::kInvalidArgument, path(), "capacity 7 (byte 24), the buffer's is 8");
  // Another clip: fewer steps, or the same number with other notes.
  std::vector<music::GoalStep> shorter(static_cast<size_t>(kSteps - 1)), other(static_cast<size_t>(kSteps));
  other[3].keys.set(5);
  ReplayBuffer a(7, std::make_shared<const music::NoteTrajectory>(shorter), kStateDim, kActDim),
      b(7, std::make_shared<const music::NoteTrajectory>(other), kStateDim, kActDim);
  expect_error(a.load(path()), ErrorCode::kInvalidArgument, path(), "a clip of 15 steps");
  expect_error(b.load(path()), ErrorCode::kInvalidArgument, path(), "with other notes");
}

}  // namespace
}  // namespace pianola::learner
