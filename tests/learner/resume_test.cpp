// The learner service (run_learner, in process, real DDS over loopback) resuming with its replay
// file: restored when valid, and when corrupt, of another job's shape or absent, logged and
// started empty: the learner runs either way. Each run stops at once (options.stop), which still
// writes a checkpoint and the replay file.
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/music/builtin.h"
#include "common/music/trajectory.h"
#include "learner/checkpoints.h"
#include "learner/replay.h"
#include "learner/service.h"
#include "tests/common/test_bus.h"

namespace pianola::learner {
namespace {

namespace fs = std::filesystem;

constexpr int kStateDim = 5, kActDim = 3, kCapacity = 100;

class ResumeWithReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = (fs::temp_directory_path() / ("pianola-resume-" + name + "-" + std::to_string(getpid()))).string();
    fs::remove_all(dir_);
    o_.job_id = "resume-" + name + "-" + std::to_string(getpid());
    o_.learner_id = "learner@test:" + std::to_string(getpid());
    o_.song = music::find_builtin_song("middle_c").value();
    o_.checkpoint_dir = dir_;
    o_.config = {{"droq.hidden", "16"},
                 {"droq.layers", "2"},
                 {"droq.batch_size", "8"},
                 {"droq.warmup_steps", "16"},
                 {"droq.replay_capacity", std::to_string(kCapacity)}};
    o_.state_dim = kStateDim;
    o_.action_dim = kActDim;
    o_.stop = [] { return true; };
    bus_ = testing::open_bus(Vendor::kCyclone, "resume-test");
  }
  void TearDown() override { fs::remove_all(dir_); }

  LearnerReport run() {
    ShutdownSignal shutdown;
    auto report = run_learner(*bus_, o_, shutdown);
    EXPECT_TRUE(report.ok()) << report.status().message();
    return report.ok() ? *report : LearnerReport{};
  }
  std::string replay_path() const { return replay_file_path(dir_, o_.job_id); }
  // A replay of this job's clip with `n` transitions, written where the learner looks.
  void write_replay(int n, int state_dim = kStateDim) const {
    auto full = music::make_trajectory(o_.song).value();
    const Clip clip = music::split_clips(full, o_.song.song_id)[0];
    auto traj = std::make_shared<const music::NoteTrajectory>(
        full.slice(static_cast<int>(clip.start_step), static_cast<int>(clip.num_steps)));
    ReplayBuffer r(kCapacity, traj, state_dim, kActDim);
    for (int i = 0; i < n; ++i) {
      Transition t;
      t.step = static_cast<uint32_t>(i % traj->num_steps());
      t.state.assign(static_cast<size_t>(state_dim), 0.1f * static_cast<float>(i));
      t.next_state.assign(static_cast<size_t>(state_dim), 0.2f);
      t.action.assign(kActDim, 0.0f);
      t.reward = 1.0f;
      ASSERT_TRUE(r.add(t).ok());
    }
    ASSERT_TRUE(r.save(replay_path()).ok());
  }

  std::string dir_;
  LearnerOptions o_;
  std::unique_ptr<Bus> bus_;
};

TEST_F(ResumeWithReplay, AValidReplayIsRestoredAndSavedAgain) {
  ASSERT_NE(bus_, nullptr);
  LearnerReport first = run();
  EXPECT_FALSE(first.resumed);
  EXPECT_EQ(first.replay_restored, 0);
  ASSERT_TRUE(fs::exists(replay_path())) << "no replay file beside the checkpoint";

  write_replay(130);  // wraps: the newest 100 are kept
  LearnerReport second = run();
  EXPECT_TRUE(second.resumed);
  EXPECT_EQ(second.replay_restored, kCapacity);
  // The restored transitions were counted in the checkpoint (0 here) or come on top of it: env
  // steps resume from the replay's 130, they are not added twice.
  EXPECT_EQ(second.env_steps, 130u);

  // The second run saved the restored buffer again: a third one finds it.
  LearnerReport third = run();
  EXPECT_EQ(third.replay_restored, kCapacity);
  EXPECT_EQ(third.env_steps, 130u);
}

TEST_F(ResumeWithReplay, ACorruptMismatchedOrMissingReplayIsLoggedAndTheLearnerStartsEmpty) {
  ASSERT_NE(bus_, nullptr);
  (void)run();
  write_replay(40);
  {
    std::fstream f(replay_path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(300);
    f.put('\x7f');
  }
  LearnerReport corrupt_run = run();
  EXPECT_TRUE(corrupt_run.resumed);
  EXPECT_EQ(corrupt_run.replay_restored, 0);

  write_replay(40, kStateDim + 1);  // another hand's transitions
  LearnerReport mismatch_run = run();
  EXPECT_TRUE(mismatch_run.resumed);
  EXPECT_EQ(mismatch_run.replay_restored, 0);

  fs::remove(replay_path());
  LearnerReport missing_run = run();
  EXPECT_TRUE(missing_run.resumed);
  EXPECT_EQ(missing_run.replay_restored, 0);

  // save_replay off: the file is neither read nor written.
  write_replay(40);
  o_.save_replay = false;
  const auto written = fs::last_write_time(replay_path());
  LearnerReport off_run = run();
  EXPECT_EQ(off_run.replay_restored, 0);
  EXPECT_EQ(fs::last_write_time(replay_path()), written);
}

}  // namespace
}  // namespace pianola::learner
