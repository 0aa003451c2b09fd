// The learner service's measurements that every algorithm shares: stat windows, policy lag and
// evaluation tracking.
#include "learner/telemetry.h"

#include <gtest/gtest.h>

namespace pianola::learner {
namespace {

TEST(TelemetryWindow, MeansAndLastValuesFillTheirFieldsAndTheRestIsLogged) {
  TelemetryWindow w;
  w.add({{"critic_loss", 1.0f, Stat::Reduce::kMean},
         {"temperature", 0.5f, Stat::Reduce::kLast},
         {"bc_loss", 2.0f, Stat::Reduce::kMean}});
  w.add({{"critic_loss", 3.0f, Stat::Reduce::kMean},
         {"temperature", 0.25f, Stat::Reduce::kLast},
         {"bc_loss", 4.0f, Stat::Reduce::kMean}});
  EXPECT_EQ(w.updates(), 2u);
  EXPECT_FLOAT_EQ(w.value("critic_loss"), 2.0f);
  EXPECT_FLOAT_EQ(w.value("temperature"), 0.25f);
  EXPECT_FLOAT_EQ(w.value("absent"), 0.0f);
  LearnerTelemetry t;
  t.actor_loss = 9;  // no stat names it: reset to 0
  w.fill(t);
  EXPECT_FLOAT_EQ(t.critic_loss, 2.0f);
  EXPECT_FLOAT_EQ(t.temperature, 0.25f);
  EXPECT_FLOAT_EQ(t.actor_loss, 0.0f);
  EXPECT_FLOAT_EQ(t.q_mean, 0.0f);
  EXPECT_EQ(w.off_wire_summary(), ", bc_loss 3");
  w.reset();
  EXPECT_EQ(w.updates(), 0u);
  EXPECT_EQ(w.off_wire_summary(), "");
  EXPECT_FLOAT_EQ(w.value("critic_loss"), 0.0f);
}

TEST(LagMeter, MeanSinceTheLastTake) {
  LagMeter m;
  EXPECT_FLOAT_EQ(m.take_mean(), 0.0f);
  m.add(1);
  m.add(4);
  EXPECT_FLOAT_EQ(m.take_mean(), 2.5f);
  EXPECT_FLOAT_EQ(m.take_mean(), 0.0f);
}

TEST(EvalTracker, KeepsLastAndBestEvaluationAndTheLastTrainingReturn) {
  EvalTracker e;
  EXPECT_FALSE(e.reached(0.5));
  EpisodeStats s;
  s.mode = EpisodeMode::kEval;
  s.f1 = 0.75f;
  e.record(s);
  s.f1 = 0.25f;
  e.record(s);
  s.mode = EpisodeMode::kExplore;
  s.f1 = 1.0f;  // an exploration episode's F1 is not an evaluation
  s.episode_return = 12.5f;
  e.record(s);
  const auto snap = e.snapshot();
  EXPECT_DOUBLE_EQ(snap.last_eval_f1, 0.25);
  EXPECT_DOUBLE_EQ(snap.best_eval_f1, 0.75);
  EXPECT_DOUBLE_EQ(snap.last_return, 12.5);
  EXPECT_TRUE(e.reached(0.25));
  EXPECT_FALSE(e.reached(0.5));  // the last one counts, not the best
  EXPECT_FALSE(e.reached(0));    // 0: no target
}

}  // namespace
}  // namespace pianola::learner
