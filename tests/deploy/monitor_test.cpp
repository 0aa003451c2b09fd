// The monitor's model: what it shows from the samples it is fed (no DDS here; the process-level
// check that `pianola monitor --once --json` sees a real fleet is in scheduler/lease_fleet_test.cpp).
#include "deploy/fleet/monitor.h"

#include <gtest/gtest.h>

namespace pianola {
namespace {

TEST(Sparkline, ScalesToTheGivenRangeOrTheValuesOwn) {
  EXPECT_EQ(sparkline({0.0f, 0.5f, 1.0f}, 0.0f, 1.0f), "▁▅█");
  EXPECT_EQ(sparkline({10.0f, 20.0f}), "▁█");
  EXPECT_EQ(sparkline({3.0f, 3.0f}), "▅▅");              // a flat series sits in the middle
  EXPECT_EQ(sparkline({2.0f, 0.5f}, 0.0f, 1.0f), "█▅");  // clamped
  EXPECT_EQ(sparkline({}), "");
}

TEST(MonitorModel, AggregatesJobsActorsAndNodesAndForgetsTheSilent) {
  MonitorModel m;
  const double t0 = 1000;
  LearnerTelemetry l;
  l.job_id = "q1-0";
  l.learner_id = "learner@a";
  l.env_steps = 1234;
  l.updates_per_s = 25;
  l.policy_lag = 1.5f;
  l.updates_per_insert = 0.098f;
  l.target_updates_per_insert = 0.1f;
  l.held = true;
  m.on(l, t0);
  for (int i = 0; i < 3; ++i) {
    ActorTelemetry a;
    a.actor_id = "actor-" + std::to_string(i);
    a.job_id = i < 2 ? "q1-0" : "q1-1";
    a.host = i == 0 ? "node-a" : "node-b";
    a.steps_per_s = 100.0f * static_cast<float>(i + 1);
    a.credit_wait_fraction = i == 0 ? 0.5f : 0.25f;
    m.on(a, t0);
  }
  EpisodeStats e;
  e.job_id = "q1-0";
  e.mode = EpisodeMode::kEval;
  e.f1 = 0.75f;
  m.on(e, t0);
  e.mode = EpisodeMode::kExplore;
  e.episode_return = 12;
  m.on(e, t0);

  const std::string j = m.json(t0 + 1);
  EXPECT_NE(j.find("\"job_id\":\"q1-0\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"actors\":2,\"steps_per_s\":300.0,\"actors_held\":0.375"), std::string::npos)
      << j;  // actors 0 and 1: held half and a quarter of the time
  EXPECT_NE(j.find("\"eval_f1\":[0.75]"), std::string::npos) << j;
  EXPECT_NE(j.find("{\"host\":\"node-b\",\"actors\":2,\"steps_per_s\":500.0}"), std::string::npos) << j;
  EXPECT_NE(j.find("\"scheduler\":null"), std::string::npos) << j;

  MonitorView v;
  const std::string screen = m.render(v, t0 + 1);
  EXPECT_NE(screen.find("q1-0"), std::string::npos) << screen;
  EXPECT_NE(screen.find("training"), std::string::npos) << screen;
  EXPECT_NE(screen.find("0.10/0.10"), std::string::npos) << "achieved/target ratio: " << screen;
  EXPECT_NE(screen.find(" 38%"), std::string::npos) << "the job's actors held: " << screen;
  v.focus = "q1-1";
  const std::string focused = m.render(v, t0 + 1);
  EXPECT_EQ(focused.find("q1-0 "), std::string::npos) << focused;
  EXPECT_NE(focused.find("actor-2"), std::string::npos) << focused;
  // By lag, the job with a learner (lag 1.5) before the one without.
  EXPECT_EQ(m.jobs(MonitorSort::kLag, t0 + 1).front(), "q1-0");

  // Silence: stale after kStaleS, forgotten after kForgetS.
  EXPECT_NE(m.render(MonitorView{}, t0 + kStaleS + 1).find("stale"), std::string::npos);
  EXPECT_TRUE(m.jobs(MonitorSort::kJob, t0 + kForgetS + 1).empty());
}

}  // namespace
}  // namespace pianola

namespace pianola {
namespace {

TEST(MonitorModel, ADaggerJobShowsItsCollectionUnderItsRow) {
  MonitorModel m;
  LearnerTelemetry l;
  l.job_id = "q1-0.dagger";
  l.dagger = true;
  l.trajectories = 26;
  l.expert_trajectories = 6;
  l.trajectories_recorded = 25;
  l.student_return = 604.8f;
  l.target_return = 541.8f;
  l.student_eval_f1 = 0.685f;
  l.target_eval_f1 = 0.663f;
  l.expert_f1 = 0.737f;
  m.on(l, 1000);
  LearnerTelemetry specialist;
  specialist.job_id = "q1-0";
  m.on(specialist, 1000);
  const std::string screen = m.render(MonitorView{}, 1001);
  EXPECT_NE(screen.find("collection: 26 trajectories (6 expert), 25 recorded; student return 604.8 / target 541.8, "
                        "student eval F1 0.685 / target 0.663 (expert 0.737)"),
            std::string::npos)
      << screen;
  EXPECT_EQ(screen.find("collection:"), screen.rfind("collection:")) << "only the dagger job has one: " << screen;
  const std::string j = m.json(1001);
  EXPECT_NE(j.find("\"trajectories_recorded\":25"), std::string::npos) << j;
}

}  // namespace
}  // namespace pianola
