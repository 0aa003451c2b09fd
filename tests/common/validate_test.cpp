#include "common/dds/validate.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "common/cli/args.h"

namespace pianola {
namespace {

Transition good() {
  Transition t;
  t.job_id = "j";
  t.state.assign(kStateDim, 0.0f);
  t.next_state.assign(kStateDim, 0.0f);
  t.action.assign(kActionDim, 0.0f);
  return t;
}

TEST(Validate, ObservationLayoutAddsUpTo1144) {
  EXPECT_EQ(kObservationDim, 1144);
  EXPECT_EQ(kStateDim, 165);
  EXPECT_EQ(kActionDim, 39);
}

TEST(Validate, TransitionChecksLengthsFinitenessRangeAndJob) {
  EXPECT_FALSE(validate(good()).has_value());
  auto t = good();
  t.state.pop_back();
  ASSERT_TRUE(validate(t).has_value());
  EXPECT_NE(validate(t)->find("next_state has 165 values, expected 164"), std::string::npos) << *validate(t);
  t = good();
  t.next_state[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(validate(t).value_or("").find("next_state[3] is not finite"), std::string::npos);
  t = good();
  t.action[38] = -1.5f;
  EXPECT_NE(validate(t).value_or("").find("action[38]"), std::string::npos);
  t = good();
  t.reward = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(validate(t).has_value());
  t = good();
  t.job_id.clear();
  EXPECT_NE(validate(t).value_or("").find("job_id"), std::string::npos);
}

// Another hand's sizes pass (the learner checks them against its job); sizes no hand has do not.
TEST(Validate, TransitionSizesAreBoundedNotShadowSized) {
  auto t = good();
  t.state.assign(40, 0.0f);
  t.next_state.assign(40, 0.0f);
  t.action.assign(7, 0.0f);
  EXPECT_FALSE(validate(t).has_value()) << *validate(t);
  t.state.clear();
  t.next_state.clear();
  EXPECT_NE(validate(t).value_or("").find("state has 0 values, expected 1..1024"), std::string::npos);
  t = good();
  t.state.assign(kMaxStateDim + 1, 0.0f);
  t.next_state = t.state;
  EXPECT_NE(validate(t).value_or("").find("state has 1025 values, expected 1..1024"), std::string::npos);
  t = good();
  t.action.assign(kMaxActionDim + 1, 0.0f);
  EXPECT_NE(validate(t).value_or("").find("action has 129 values, expected 1..128"), std::string::npos);
}

TEST(Validate, JobSpecDeclaresBoundedSizes) {
  JobSpec j;
  j.job_id = "j";
  j.song_spec.song_id = "s";
  j.song_spec.stretch = 1;
  j.clip_spec.num_steps = 10;
  j.state_dim = kStateDim;
  j.action_dim = kActionDim;
  EXPECT_FALSE(validate(j).has_value()) << *validate(j);
  j.state_dim = 0;
  EXPECT_NE(validate(j).value_or("").find("state_dim has 0 values"), std::string::npos);
  j.state_dim = kStateDim;
  j.action_dim = kMaxActionDim + 1;
  EXPECT_NE(validate(j).value_or("").find("action_dim has 129 values"), std::string::npos);
}

TEST(Validate, TransitionBatchNeedsOneToSixtyFourValidTransitionsOfItsJobAndActor) {
  TransitionBatch b;
  b.job_id = "j";
  b.actor_id = "a";
  EXPECT_NE(validate(b).value_or("").find("batch has 0 transitions, expected 1..64"), std::string::npos);
  Transition t = good();
  t.actor_id = "a";
  b.transitions.assign(kMaxTransitionBatch, t);
  EXPECT_FALSE(validate(b).has_value()) << *validate(b);
  b.transitions.push_back(t);
  EXPECT_NE(validate(b).value_or("").find("batch has 65 transitions"), std::string::npos);
  b.transitions.assign(3, t);
  b.transitions[2].state[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(validate(b).value_or("").find("transitions[2]: state[5] is not finite"), std::string::npos)
      << validate(b).value_or("");
  b.transitions.assign(3, t);
  b.transitions[1].actor_id = "b";
  EXPECT_NE(validate(b).value_or("").find("transitions[1] is of job 'j' from 'b', not the batch's 'j' from 'a'"),
            std::string::npos)
      << validate(b).value_or("");
  b.transitions.assign(3, t);
  b.job_id.clear();
  EXPECT_NE(validate(b).value_or("").find("job_id is empty"), std::string::npos);
}

TEST(Validate, TensorShapeMustMatchValues) {
  Tensor t{"w", {2, 3}, std::vector<float>(6, 1.0f)};
  EXPECT_FALSE(validate(t).has_value());
  t.values.pop_back();
  EXPECT_NE(validate(t).value_or("").find("shape needs 6"), std::string::npos);
  PolicyWeights w;
  w.job_id = "j";
  w.version = 0;
  EXPECT_TRUE(validate(w).has_value()) << "version 0 means no weights";
}

TEST(Validate, NotesOutsideThe88KeysAreInvalid) {
  Note n{20, 64, 0.0, 1.0};
  EXPECT_NE(validate(n).value_or("").find("outside the 88 keys"), std::string::npos);
  n.pitch = 108;
  EXPECT_FALSE(validate(n).has_value());
  n.offset_s = -1;
  EXPECT_TRUE(validate(n).has_value());
}

TEST(Validate, ManifestChunkCountsMustAgree) {
  CheckpointManifest m;
  m.job_id = "j";
  m.total_bytes = 10;
  m.chunk_bytes = 4;
  m.num_chunks = 3;
  m.chunk_sha256 = {"a", "b", "c"};
  EXPECT_FALSE(validate(m).has_value());
  m.num_chunks = 2;
  m.chunk_sha256 = {"a", "b"};
  EXPECT_TRUE(validate(m).has_value());
}

Result<Args> parse_words(std::vector<std::string> words) {
  const std::vector<FlagSpec> flags = {{"count", true, ""}, {"json", false, ""}, {"set", true, ""}};
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  return Args::parse(static_cast<int>(argv.size()), argv.data(), 2, flags, true);
}

// A second --set adds to the first (it used to replace it silently: `--set A --set B` lost A);
// any other flag given twice is refused.
TEST(Args, RepeatedSetMergesAndOtherRepeatsAreRefused) {
  auto a = parse_words({"pianola", "x", "--set", "droq.hidden=32,droq.lr=1", "--set=droq.lr=2"});
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(*a->get("set"), "droq.hidden=32,droq.lr=1,droq.lr=2");
  auto twice = parse_words({"pianola", "x", "--count", "1", "--count", "2"});
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("--count is given twice"), std::string::npos) << twice.status().message();
}

TEST(Args, FlagsDdsOptionsAndErrors) {
  auto a = parse_words(
      {"pianola", "topic", "echo", "--count=5", "--json", "--dds", "fastdds", "--domain", "17", "pianola/weights"});
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_EQ(a->positionals(), (std::vector<std::string>{"echo", "pianola/weights"}));
  EXPECT_EQ(*a->get_int("count", 0, 0, 10), 5);
  EXPECT_TRUE(a->has("json"));
  EXPECT_EQ(a->bus_options().vendor, Vendor::kFastDds);
  EXPECT_EQ(a->bus_options().domain, 17u);

  auto b = parse_words({"pianola", "x", "--domain", "999"});
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("--domain '999'"), std::string::npos);

  auto c = parse_words({"pianola", "x", "--colour", "red"});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("unknown flag --colour"), std::string::npos);

  auto d = parse_words({"pianola", "x", "--dds", "opendds"});
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("unknown DDS vendor 'opendds'"), std::string::npos);

  auto e = parse_words({"pianola", "x", "--json=yes"});
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("takes no value"), std::string::npos);
}

}  // namespace
}  // namespace pianola

namespace pianola {
namespace {

LabelledSteps good_chunk() {
  LabelledSteps c;
  c.job_id = "j";
  c.trajectory_id = "c/0";
  c.num_steps = 2;
  c.first_step = 10;
  c.states.assign(3 * 4, 0.5f);  // 3 states of 4 floats
  c.expert_actions.assign(2 * 3, 0.25f);
  c.actions.assign(2 * 3, -1.0f);
  c.rewards = {1.0f, 2.0f};
  c.step_f1 = {0.0f, 1.0f};
  c.last = true;
  c.total_steps = 12;
  c.episode_return = 30;
  c.f1 = 0.5f;
  c.expert_f1 = 0.9f;
  return c;
}

TEST(Validate, LabelledStepsNeedWholeRowsInRangeAndConsistentTotals) {
  EXPECT_FALSE(validate(good_chunk()).has_value());
  const auto bad = [](auto mutate) {
    LabelledSteps c = good_chunk();
    mutate(c);
    return validate(c).value_or("");
  };
  EXPECT_NE(bad([](auto& c) { c.num_steps = 0; }).find("chunk has 0 steps"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.num_steps = 65; }).find("expected 1..64"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.states.push_back(0); }).find("not a multiple of num_steps + 1"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.actions.pop_back(); }).find("actions has 5 values"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.rewards.pop_back(); }).find("rewards has 1 values"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.expert_actions[4] = 1.5f; }).find("expert_actions[4]"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.actions[0] = std::nanf(""); }).find("actions[0]"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.step_f1[1] = 1.01f; }).find("step_f1[1]"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.states[7] = INFINITY; }).find("states[7] is not finite"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.total_steps = 13; }).find("total_steps is 13"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.f1 = -0.1f; }).find("f1 is outside"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.trajectory_id.clear(); }).find("trajectory_id is empty"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.first_step = 1u << 30; }).find("past any song"), std::string::npos);
  // A chunk that is not the last carries no totals to check.
  EXPECT_FALSE(bad([](auto& c) {
                 c.last = false;
                 c.total_steps = 0;
                 c.f1 = 7;
               }).size());
  DatasetAck ack;
  ack.job_id = "j";
  ack.trajectory_ids = {"a", ""};
  EXPECT_EQ(validate(ack).value_or(""), "trajectory_ids[1] is empty");
}

}  // namespace
}  // namespace pianola
