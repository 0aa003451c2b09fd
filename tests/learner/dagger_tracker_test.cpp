// The student learner's account of a DAgger job: target return relative to the expert's warm-up
// mean, the trajectory budget, the recorder's acknowledgements, and what a checkpoint keeps.
#include "learner/dagger_tracker.h"

#include <gtest/gtest.h>

namespace pianola::learner {
namespace {

LabelledSteps last_chunk(const std::string& id, bool expert, double ret, float f1 = 0.5f) {
  LabelledSteps c;
  c.job_id = "j";
  c.trajectory_id = id;
  c.expert_acted = expert;
  c.last = true;
  c.episode_return = ret;
  c.f1 = f1;
  c.expert_f1 = 0.9f;
  return c;
}

DaggerConfig config(double fraction = 0.9, int64_t budget = 10, bool recorder = true, double f1_fraction = 0) {
  DaggerConfig c;
  c.expert_job = "e";
  c.target_return_fraction = fraction;
  c.target_f1_fraction = f1_fraction;
  c.max_trajectories = budget;
  c.require_recorder = recorder;
  return c;
}

TEST(DaggerTracker, TheTargetIsAFractionOfTheExpertsMeanWarmUpReturn) {
  DaggerTracker t(config(0.9));
  t.record(last_chunk("e1", true, 100));
  t.record(last_chunk("e2", true, 300));  // mean 200: target 180
  EXPECT_DOUBLE_EQ(t.snapshot().expert_return, 200);
  EXPECT_DOUBLE_EQ(t.snapshot().target_return, 180);
  t.record(last_chunk("s1", false, 179.9));
  EXPECT_FALSE(t.reached());  // just below: a max or the last expert return (270) would differ
  t.record(last_chunk("s2", false, 180));
  EXPECT_TRUE(t.reached());
  EXPECT_DOUBLE_EQ(t.snapshot().best_student_return, 180);
}

TEST(DaggerTracker, WithAnF1TargetTheStudentMustAlsoEvaluateAtThatShareOfTheExpertsF1) {
  DaggerTracker t(config(0.5, 10, true, 0.9));  // chunks say expert F1 0.9: target F1 0.81
  t.record(last_chunk("e1", true, 100));
  t.record(last_chunk("s1", false, 100));
  EXPECT_FALSE(t.reached());  // the return target alone is not enough
  EXPECT_TRUE(t.snapshot().reached_return);
  t.record_eval(0.80f);
  EXPECT_FALSE(t.reached());
  EXPECT_DOUBLE_EQ(t.snapshot().target_f1, 0.9 * 0.9f);
  t.record_eval(0.82f);
  EXPECT_TRUE(t.reached());
  // The F1 alone is not enough either.
  DaggerTracker u(config(0.5, 10, true, 0.9));
  u.record(last_chunk("e1", true, 100));
  u.record_eval(1.0f);
  u.record(last_chunk("s1", false, 10));
  EXPECT_FALSE(u.reached());
}

TEST(DaggerTracker, AStudentBeforeAnyExpertEpisodeReachesNothing) {
  DaggerTracker t(config(0));
  t.record(last_chunk("s1", false, 5));
  EXPECT_FALSE(t.reached());
}

TEST(DaggerTracker, EachTrajectoryCountsOnceTowardTheBudget) {
  DaggerTracker t(config(0.9, 3));
  t.record(last_chunk("a", true, 1));
  t.record(last_chunk("a", true, 1));  // the same id again (a resend the learner did not skip)
  LabelledSteps middle = last_chunk("b", true, 1);
  middle.last = false;  // not a trajectory's end
  t.record(middle);
  EXPECT_EQ(t.snapshot().trajectories, 1u);
  EXPECT_FALSE(t.budget_spent());
  t.record(last_chunk("b", true, 1));
  t.record(last_chunk("c", false, 1));
  EXPECT_TRUE(t.budget_spent());
}

TEST(DaggerTracker, AllRecordedOnlyOnceTheRecorderAcknowledgedEveryTrajectory) {
  DaggerTracker t(config());
  t.record(last_chunk("a", true, 1));
  t.record(last_chunk("b", true, 1));
  EXPECT_FALSE(t.all_recorded());
  DatasetAck ack;
  ack.job_id = "j";
  ack.trajectory_ids = {"a"};
  ack.trajectories = 1;
  t.acknowledge(ack);
  EXPECT_FALSE(t.all_recorded());
  EXPECT_EQ(t.snapshot().unrecorded, 1u);
  ack.trajectory_ids = {"b"};
  ack.trajectories = 2;
  t.acknowledge(ack);
  EXPECT_TRUE(t.wait_all_recorded(std::chrono::milliseconds(0)));
  // An ack that came before the trajectory's last chunk reached this learner still counts.
  ack.trajectory_ids = {"c"};
  t.acknowledge(ack);
  t.record(last_chunk("c", false, 1));
  EXPECT_TRUE(t.all_recorded());
  DaggerTracker no_recorder(config(0.9, 10, false));
  no_recorder.record(last_chunk("a", true, 1));
  EXPECT_TRUE(no_recorder.all_recorded());
}

TEST(DaggerTracker, ACheckpointKeepsTheCountsAndRefusesMalformedOnes) {
  DaggerTracker t(config(0.5, 10, true, 0.5));
  t.record(last_chunk("e1", true, 100));
  t.record(last_chunk("s1", false, 20, 0.25f));
  t.record_eval(0.3f);
  DaggerTracker resumed(config(0.5, 10, true, 0.5));
  ASSERT_TRUE(resumed.restore(t.to_metadata()).ok());
  const auto a = t.snapshot(), b = resumed.snapshot();
  EXPECT_EQ(b.trajectories, a.trajectories);
  EXPECT_EQ(b.expert_trajectories, 1u);
  EXPECT_DOUBLE_EQ(b.target_return, 50);
  EXPECT_DOUBLE_EQ(b.best_student_return, 20);
  EXPECT_FLOAT_EQ(b.best_student_f1, 0.25f);
  EXPECT_FLOAT_EQ(b.best_student_eval_f1, 0.3f);
  resumed.record(last_chunk("s2", false, 50));
  EXPECT_FALSE(resumed.reached());  // the eval F1 0.3 is below 0.5 x 0.9
  resumed.record_eval(0.45f);
  EXPECT_TRUE(resumed.reached());
  auto bad = t.to_metadata();
  bad["dagger_state.trajectories"] = "many";
  EXPECT_EQ(DaggerTracker(config()).restore(bad).code(), ErrorCode::kCorrupt);
  bad = t.to_metadata();
  bad["dagger_state.expert_trajectories"] = "7";  // more expert trajectories than trajectories
  EXPECT_EQ(DaggerTracker(config()).restore(bad).code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(DaggerTracker(config()).restore({}).ok());  // a checkpoint from before: zeros
}

}  // namespace
}  // namespace pianola::learner
