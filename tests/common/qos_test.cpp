#include "common/dds/qos.h"

#include <set>

#include <gtest/gtest.h>

#include "common/dds/topics.h"

namespace pianola {
namespace {

TEST(Qos, TransitionsAreReliableBoundedKeepAll) {
  const QosSpec q = qos_spec(QosProfile::kTransitions);
  EXPECT_TRUE(q.reliable);
  EXPECT_TRUE(q.keep_all) << "keep-last drops data under bursts";
  EXPECT_FALSE(q.transient_local);
  EXPECT_GT(q.max_samples, 0) << "keep-all needs bounded resources for back-pressure";
  EXPECT_GT(q.max_blocking_s, 1.0);
  // A writer's window of unacknowledged batches: bounded, below what readers hold.
  EXPECT_GT(q.writer_max_samples, 0);
  EXPECT_LT(q.writer_max_samples, q.max_samples);
  const QosSpec w = writer_qos(q);
  EXPECT_EQ(w.max_samples, q.writer_max_samples);
  EXPECT_EQ(w.max_samples_per_instance, q.writer_max_samples);
  EXPECT_FALSE(qos_problem(w).has_value());
  EXPECT_EQ(writer_qos(qos_spec(QosProfile::kControl)).max_samples, qos_spec(QosProfile::kControl).max_samples)
      << "no window set: a writer keeps the profile's limits";
}

TEST(Qos, WeightsAndCheckpointsReachLateJoiners) {
  for (QosProfile p : {QosProfile::kWeights, QosProfile::kCheckpoints}) {
    const QosSpec q = qos_spec(p);
    EXPECT_TRUE(q.reliable) << profile_name(p);
    EXPECT_TRUE(q.transient_local) << profile_name(p);
    EXPECT_FALSE(q.keep_all) << profile_name(p);
    EXPECT_EQ(q.depth, 1) << "only the latest per key";
    EXPECT_GE(q.max_instances, 1000) << "one instance per job (Fast DDS defaults to 10)";
  }
}

TEST(Qos, TelemetryIsBestEffortAndControlReliable) {
  EXPECT_FALSE(qos_spec(QosProfile::kTelemetry).reliable);
  EXPECT_TRUE(qos_spec(QosProfile::kControl).reliable);
  EXPECT_TRUE(qos_spec(QosProfile::kControl).keep_all);
}

TEST(Qos, EveryProfileIsConsistentAndInconsistencyIsNamed) {
  for (QosProfile p : {QosProfile::kTransitions, QosProfile::kWeights, QosProfile::kCheckpoints, QosProfile::kTelemetry,
                       QosProfile::kControl})
    EXPECT_FALSE(qos_problem(qos_spec(p)).has_value()) << profile_name(p) << ": " << *qos_problem(qos_spec(p));
  QosSpec q;
  q.max_samples = 64;
  q.max_instances = 64;
  q.max_samples_per_instance = 3;
  q.depth = 3;
  ASSERT_TRUE(qos_problem(q).has_value());
  EXPECT_NE(qos_problem(q)->find("max_samples (64) < max_instances (64) * max_samples_per_instance (3)"),
            std::string::npos);
}

TEST(Qos, ProfileNamesRoundTrip) {
  for (QosProfile p : {QosProfile::kTransitions, QosProfile::kWeights, QosProfile::kCheckpoints, QosProfile::kTelemetry,
                       QosProfile::kControl}) {
    auto back = profile_from_name(profile_name(p));
    ASSERT_TRUE(back.has_value());
    EXPECT_EQ(*back, p);
  }
  EXPECT_FALSE(profile_from_name("nope").has_value());
}

TEST(Topics, NamesAreUniqueAndResolvable) {
  std::set<std::string_view> names;
  for (const auto& t : all_topics()) {
    EXPECT_TRUE(names.insert(t.name).second) << t.name;
    ASSERT_EQ(find_topic(t.name), &t);
    EXPECT_EQ(t.name.rfind("pianola/", 0), 0u) << t.name;
  }
  EXPECT_EQ(find_topic("pianola/none"), nullptr);
  EXPECT_EQ(find_topic(topics::kTransitions)->type, TypeId::kTransitionBatch);
  EXPECT_EQ(find_topic(topics::kWeights)->profile, QosProfile::kWeights);
}

}  // namespace
}  // namespace pianola
