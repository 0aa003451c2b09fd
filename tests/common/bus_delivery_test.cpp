// Delivery guarantees of the bus over real loopback DDS: cross-vendor bulk with every value checked,
// keep-all under a burst, transient-local late joiners, and malformed samples dropped and counted.
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <map>
#include <mutex>
#include <thread>
#include <tuple>

#include <gtest/gtest.h>

#include "tests/common/test_bus.h"

namespace pianola {
namespace {

using testing::open_bus;
using testing::private_topic;

Transition step_transition(uint32_t step, const std::string& job = "job-a") {
  Transition t;
  t.job_id = job;
  t.actor_id = "actor-1";
  t.episode = 7;
  t.step = step;
  t.policy_version = 3;
  t.state.resize(kStateDim);
  t.next_state.resize(kStateDim);
  t.action.resize(kActionDim);
  for (int i = 0; i < kStateDim; ++i) {
    t.state[i] = static_cast<float>(step) * 0.5f + static_cast<float>(i);
    t.next_state[i] = static_cast<float>(step) * 0.25f - static_cast<float>(i);
  }
  for (int i = 0; i < kActionDim; ++i) t.action[i] = std::sin(static_cast<float>(step + i));
  t.reward = static_cast<float>(step) / 3.0f;
  t.terminal = step % 550 == 549;
  return t;
}

// Receives transitions in order and checks each against step_transition(expected step).
struct TransitionSink {
  std::mutex mu;
  std::condition_variable cv;
  uint32_t next = 0;
  uint64_t mismatched = 0;
  std::chrono::microseconds per_sample_delay{0};

  void on(const Transition& t) {
    if (per_sample_delay.count() > 0) std::this_thread::sleep_for(per_sample_delay);
    std::lock_guard lock(mu);
    if (!(t == step_transition(next))) ++mismatched;
    next = t.step + 1;
    cv.notify_all();
  }
  bool wait_for(uint32_t n, std::chrono::seconds timeout) {
    std::unique_lock lock(mu);
    return cv.wait_for(lock, timeout, [&] { return next >= n; });
  }
};

using VendorPair = std::tuple<Vendor, Vendor>;
std::string pair_name(const ::testing::TestParamInfo<VendorPair>& info) {
  return std::string(testing::vendor_label(std::get<0>(info.param))) + "To" +
         testing::vendor_label(std::get<1>(info.param));
}
const auto kAllPairs = ::testing::Values(
    std::make_tuple(Vendor::kCyclone, Vendor::kCyclone), std::make_tuple(Vendor::kFastDds, Vendor::kFastDds),
    std::make_tuple(Vendor::kCyclone, Vendor::kFastDds), std::make_tuple(Vendor::kFastDds, Vendor::kCyclone));

// Sends `count` transitions as fast as the writer allows and checks every one arrives, equal and in
// order, through the transitions profile (reliable, bounded keep-all).
void send_and_check(Vendor wv, Vendor rv, uint32_t count, std::chrono::microseconds reader_delay) {
  auto wbus = open_bus(wv, "writer");
  auto rbus = open_bus(rv, "reader");
  ASSERT_TRUE(wbus && rbus);
  const std::string topic = private_topic("transitions");
  const QosSpec qos = qos_spec(QosProfile::kTransitions);
  TransitionSink sink;
  sink.per_sample_delay = reader_delay;
  SubscribeOptions<Transition> so;
  so.qos = qos;
  auto sub = rbus->subscribe<Transition>(
      topic, [&](const Transition& t) { sink.on(t); }, so);
  ASSERT_TRUE(sub.ok()) << sub.status().message();
  auto pub = wbus->publisher<Transition>(topic, qos);
  ASSERT_TRUE(pub.ok()) << pub.status().message();
  ASSERT_TRUE(pub->wait_for_readers(1, std::chrono::seconds(20)));
  ASSERT_TRUE(sub->wait_for_writers(1, std::chrono::seconds(20)));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // both sides of the match settle

  for (uint32_t i = 0; i < count; ++i) {
    Status st = pub->write(step_transition(i));
    ASSERT_TRUE(st.ok()) << "write " << i << ": " << st.message();
  }
  ASSERT_TRUE(sink.wait_for(count, std::chrono::seconds(120))) << "only " << sink.next << " of " << count << " arrived";
  std::lock_guard lock(sink.mu);
  EXPECT_EQ(sink.next, count);
  EXPECT_EQ(sink.mismatched, 0u) << "samples arrived changed or out of order";
  EXPECT_EQ(sub->dropped(), 0u);
  EXPECT_EQ(sub->stats().delivered.load(), count);
}

class Delivery : public ::testing::TestWithParam<VendorPair> {};

TEST_P(Delivery, ThousandsOfTransitionsArriveExactlyAndInOrder) {
  send_and_check(std::get<0>(GetParam()), std::get<1>(GetParam()), 5000, std::chrono::microseconds(0));
}

TEST_P(Delivery, KeepAllLosesNothingUnderABurstToASlowReader) {
  // The reader is slower than the writer (50 us per sample): a keep-last history would overflow and
  // drop; keep-all with bounded resources must push back on the writer instead.
  // Fast DDS -> Cyclone once lost hundreds of samples here when the machine was loaded: the Cyclone
  // reader skipped what it was missing when it processed its first heartbeat from the writer. The
  // Fast DDS writer now waits for a newly matched reader's acknowledgement (fastdds_backend.cpp).
  send_and_check(std::get<0>(GetParam()), std::get<1>(GetParam()), 10000, std::chrono::microseconds(50));
}

TEST_P(Delivery, TransitionBatchesArriveWholeAndInOrderAndTheStreamProbeIsNeverSeen) {
  // What pianola/transitions carries. A Fast DDS writer opens the stream to each new reader with a
  // probe (an empty batch) that every reader drops before validation: nothing of it may show.
  const auto [wv, rv] = GetParam();
  auto wbus = open_bus(wv, "writer");
  auto rbus = open_bus(rv, "reader");
  ASSERT_TRUE(wbus && rbus);
  const std::string topic = private_topic("batches");
  const QosSpec qos = qos_spec(QosProfile::kTransitions);
  constexpr uint32_t kBatches = 300, kSteps = kDefaultTransitionBatch;
  TransitionSink sink;
  std::atomic<uint32_t> batches{0}, wrong_size{0};
  SubscribeOptions<TransitionBatch> so;
  so.qos = qos;
  auto sub = rbus->subscribe<TransitionBatch>(
      topic,
      [&](const TransitionBatch& b) {
        if (b.transitions.size() != kSteps) ++wrong_size;
        for (const Transition& t : b.transitions) sink.on(t);
        ++batches;
      },
      so);
  ASSERT_TRUE(sub.ok()) << sub.status().message();
  auto pub = wbus->publisher<TransitionBatch>(topic, qos);
  ASSERT_TRUE(pub.ok()) << pub.status().message();
  ASSERT_TRUE(pub->wait_for_readers(1, std::chrono::seconds(20)));
  // Both sides matched, as in the tests above: a volatile stream may lose what is written before
  // the reader has matched the writer (platform notes). The Fast DDS writer still opens the stream
  // with its probe, since its first write after a match is the confirmed one.
  ASSERT_TRUE(sub->wait_for_writers(1, std::chrono::seconds(20)));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  TransitionBatch b;
  b.job_id = "job-a";
  b.actor_id = "actor-1";
  b.transitions.resize(kSteps);
  for (uint32_t i = 0; i < kBatches; ++i) {
    for (uint32_t k = 0; k < kSteps; ++k) b.transitions[k] = step_transition(i * kSteps + k);
    Status st = pub->write(b);
    ASSERT_TRUE(st.ok()) << "batch " << i << ": " << st.message();
  }
  ASSERT_TRUE(sink.wait_for(kBatches * kSteps, std::chrono::seconds(120)))
      << "only " << sink.next << " of " << kBatches * kSteps << " transitions arrived";
  // The sink's last transition is counted inside the last callback, before that callback counts its
  // batch and the bus its delivery: wait for those too (a loaded CI run saw 299 of 300).
  EXPECT_TRUE(wait_until([&] { return batches.load() == kBatches && sub->stats().delivered.load() == kBatches; },
                         std::chrono::seconds(10)));
  std::lock_guard lock(sink.mu);
  EXPECT_EQ(sink.mismatched, 0u) << "transitions arrived changed, out of order, or not from step 0";
  EXPECT_EQ(batches.load(), kBatches);
  EXPECT_EQ(wrong_size.load(), 0u);
  EXPECT_EQ(sub->stats().delivered.load(), kBatches);
  EXPECT_EQ(sub->stats().invalid.load(), 0u) << "the stream probe was validated";
  EXPECT_EQ(sub->stats().skipped.load(), 0u);
  EXPECT_EQ(sub->dropped(), 0u);
}

TEST_P(Delivery, LateJoinerReceivesLatestTransientLocalWeights) {
  const auto [wv, rv] = GetParam();
  auto wbus = open_bus(wv, "learner");
  ASSERT_TRUE(wbus);
  const std::string topic = private_topic("weights");
  const QosSpec qos = qos_spec(QosProfile::kWeights);
  auto pub = wbus->publisher<PolicyWeights>(topic, qos);
  ASSERT_TRUE(pub.ok()) << pub.status().message();
  auto weights = [](const std::string& job, uint64_t version) {
    PolicyWeights w;
    w.job_id = job;
    w.version = version;
    w.architecture = "test";
    w.tensors.push_back({"w", {2, 3}, {1, 2, 3, 4, 5, static_cast<float>(version)}});
    return w;
  };
  for (uint64_t v = 1; v <= 3; ++v) ASSERT_TRUE(pub->write(weights("job-a", v)).ok());
  ASSERT_TRUE(pub->write(weights("job-b", 1)).ok());

  // The reader's process joins only now.
  auto rbus = open_bus(rv, "late-actor");
  ASSERT_TRUE(rbus);
  std::mutex mu;
  std::condition_variable cv;
  std::map<std::string, std::vector<uint64_t>> got;
  SubscribeOptions<PolicyWeights> so;
  so.qos = qos;
  auto sub = rbus->subscribe<PolicyWeights>(
      topic,
      [&](const PolicyWeights& w) {
        std::lock_guard lock(mu);
        got[w.job_id].push_back(w.version);
        EXPECT_EQ(w.tensors.at(0).values.at(5), static_cast<float>(w.version));
        cv.notify_all();
      },
      so);
  ASSERT_TRUE(sub.ok()) << sub.status().message();
  std::unique_lock lock(mu);
  ASSERT_TRUE(cv.wait_for(lock, std::chrono::seconds(20), [&] { return got.size() == 2; }));
  EXPECT_EQ(got["job-a"], std::vector<uint64_t>{3}) << "a late joiner gets only the latest version per job";
  EXPECT_EQ(got["job-b"], std::vector<uint64_t>{1});
}

TEST_P(Delivery, MalformedAndForeignSamplesAreCountedNotDelivered) {
  const auto [wv, rv] = GetParam();
  auto wbus = open_bus(wv, "writer");
  auto rbus = open_bus(rv, "reader");
  ASSERT_TRUE(wbus && rbus);
  const std::string topic = private_topic("transitions");
  const QosSpec qos = qos_spec(QosProfile::kTransitions);
  std::mutex mu;
  std::vector<Transition> delivered;
  SubscribeOptions<Transition> so;
  so.qos = qos;
  so.want = [](const Transition& t) { return t.job_id != "job-elsewhere"; };  // quietly skipped
  so.accept = [](const Transition& t) -> Invalid {
    if (t.job_id != "job-a") return "unknown job '" + t.job_id + "'";
    return std::nullopt;
  };
  auto sub = rbus->subscribe<Transition>(
      topic,
      [&](const Transition& t) {
        std::lock_guard lock(mu);
        delivered.push_back(t);
      },
      so);
  ASSERT_TRUE(sub.ok());
  auto pub = wbus->publisher<Transition>(topic, qos);
  ASSERT_TRUE(pub.ok());
  ASSERT_TRUE(pub->wait_for_readers(1, std::chrono::seconds(20)));
  ASSERT_TRUE(sub->wait_for_writers(1, std::chrono::seconds(20)));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));

  std::vector<Transition> bad;
  bad.push_back(step_transition(100));
  bad.back().state.resize(12);  // not next_state's length
  bad.push_back(step_transition(101));
  bad.back().action.assign(kMaxActionDim + 1, 0.0f);  // more than any hand has
  bad.push_back(step_transition(102));
  bad.back().next_state[9] = std::numeric_limits<float>::quiet_NaN();
  bad.push_back(step_transition(103));
  bad.back().reward = std::numeric_limits<float>::infinity();
  bad.push_back(step_transition(104));
  bad.back().action[0] = 3.0f;  // outside [-1, 1]
  bad.push_back(step_transition(105));
  bad.back().job_id.clear();

  for (uint32_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(pub->write(step_transition(i)).ok());
    ASSERT_TRUE(pub->write(bad[i]).ok());
  }
  for (size_t i = 4; i < bad.size(); ++i) ASSERT_TRUE(pub->write(bad[i]).ok());
  ASSERT_TRUE(pub->write(step_transition(200, "job-other")).ok());
  ASSERT_TRUE(pub->write(step_transition(201, "job-other")).ok());
  for (uint32_t i = 0; i < 3; ++i) ASSERT_TRUE(pub->write(step_transition(300 + i, "job-elsewhere")).ok());
  ASSERT_TRUE(pub->write(step_transition(4)).ok());

  ASSERT_TRUE(
      wait_until([&] { return sub->stats().delivered.load() + sub->dropped() + sub->stats().skipped.load() >= 16; },
                 std::chrono::seconds(20)));
  EXPECT_EQ(sub->stats().skipped.load(), 3u);
  EXPECT_EQ(sub->stats().delivered.load(), 5u);
  EXPECT_EQ(sub->stats().invalid.load(), 6u);
  EXPECT_EQ(sub->stats().rejected.load(), 2u);
  std::lock_guard lock(mu);
  ASSERT_EQ(delivered.size(), 5u);
  for (uint32_t i = 0; i < 5; ++i) EXPECT_TRUE(delivered[i] == step_transition(i)) << i;
}

INSTANTIATE_TEST_SUITE_P(Vendors, Delivery, kAllPairs, pair_name);

TEST(Bus, RegisteredTopicsRefuseTheWrongType) {
  auto bus = open_bus(Vendor::kCyclone);
  ASSERT_TRUE(bus);
  auto pub = bus->publisher<Note>(topics::kTransitions);
  ASSERT_FALSE(pub.ok());
  EXPECT_NE(pub.status().message().find("carries TransitionBatch"), std::string::npos) << pub.status().message();
  auto unknown = bus->publisher<Note>("no/such/topic");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), ErrorCode::kNotFound);
}

TEST(Bus, BadVendorConfigFileIsAClearError) {
  for (Vendor v : {Vendor::kCyclone, Vendor::kFastDds}) {
    BusOptions o = testing::test_bus_options(v, "bad-config");
    o.domain = PIANOLA_TEST_DOMAIN + 1;  // Cyclone keeps the first config of a domain per process
    o.config_file = "/nonexistent/pianola-dds.xml";
    auto bus = Bus::open(o);
    ASSERT_FALSE(bus.ok()) << vendor_name(v);
    EXPECT_NE(bus.status().message().find("/nonexistent/pianola-dds.xml"), std::string::npos) << bus.status().message();
  }
}

}  // namespace
}  // namespace pianola
