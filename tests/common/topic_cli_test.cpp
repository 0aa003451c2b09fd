// `pianola topic list | echo | hz` as separate processes against a publisher in this test, across
// vendors (the tool on Fast DDS, the publisher on Cyclone and the reverse).
#include <atomic>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "common/process.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

// Publishes actor telemetry at ~20 Hz until destroyed.
class TelemetrySource {
 public:
  explicit TelemetrySource(Vendor v) : bus_(testing::open_bus(v, "fake-actor")) {
    auto pub = bus_->publisher<ActorTelemetry>(topics::kActorTelemetry);
    EXPECT_TRUE(pub.ok()) << pub.status().message();
    pub_ = std::move(pub).value();
    thread_ = std::thread([this] {
      uint64_t n = 0;
      while (!stop_) {
        ActorTelemetry t;
        t.actor_id = "a1";
        t.job_id = "job-x";
        t.env_steps = ++n;
        t.steps_per_s = 812.5f;
        EXPECT_TRUE(pub_.write(t).ok());
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~TelemetrySource() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::unique_ptr<Bus> bus_;
  Publisher<ActorTelemetry> pub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct CliRun {
  int rc = -1;
  std::string out;
};

CliRun pianola(std::vector<std::string> args, Vendor v) {
  std::vector<std::string> argv = {PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.insert(argv.end(), {"--dds", std::string(vendor_name(v)), "--domain", std::to_string(PIANOLA_TEST_DOMAIN)});
  auto child = ChildProcess::spawn(argv, {{}, true, {}});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  r.out = child->read_stdout();
  r.rc = child->wait(std::chrono::seconds(60)).value_or(-1);
  return r;
}

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

class TopicCli : public ::testing::TestWithParam<std::tuple<Vendor, Vendor>> {};

TEST_P(TopicCli, EchoPrintsExactlyCountSamplesAsJson) {
  const auto [source, tool] = GetParam();
  TelemetrySource src(source);
  const CliRun r =
      pianola({"topic", "echo", "pianola/telemetry/actor", "--count", "3", "--json", "--timeout", "30"}, tool);
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto ls = lines(r.out);
  ASSERT_EQ(ls.size(), 3u) << r.out;
  for (const auto& l : ls) {
    EXPECT_EQ(l.front(), '{') << l;
    EXPECT_NE(l.find("\"actor_id\":\"a1\""), std::string::npos) << l;
    EXPECT_NE(l.find("\"steps_per_s\":812.5"), std::string::npos) << l;
  }
}

TEST_P(TopicCli, HzReportsTheRate) {
  const auto [source, tool] = GetParam();
  TelemetrySource src(source);
  const CliRun r = pianola({"topic", "hz", "pianola/telemetry/actor", "--count", "3", "--window", "2", "--json"}, tool);
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto ls = lines(r.out);
  ASSERT_EQ(ls.size(), 3u) << r.out;
  const auto pos = ls.back().find("\"rate_hz\":");
  ASSERT_NE(pos, std::string::npos) << ls.back();
  const double rate = std::stod(ls.back().substr(pos + 10));
  EXPECT_GT(rate, 8.0) << ls.back();  // published at ~20 Hz (sleep 50 ms per sample)
  EXPECT_LT(rate, 25.0) << ls.back();
}

TEST_P(TopicCli, ListSeesTheWriter) {
  const auto [source, tool] = GetParam();
  TelemetrySource src(source);
  const CliRun r = pianola({"topic", "list", "--json", "--wait", "6"}, tool);
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto pos = r.out.find("\"topic\":\"pianola/telemetry/actor\"");
  ASSERT_NE(pos, std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"type\":\"pianola::wire::ActorTelemetry\",\"writers\":1", pos), std::string::npos) << r.out;
}

INSTANTIATE_TEST_SUITE_P(Vendors, TopicCli,
                         ::testing::Values(std::make_tuple(Vendor::kCyclone, Vendor::kFastDds),
                                           std::make_tuple(Vendor::kFastDds, Vendor::kCyclone)),
                         [](const auto& p) {
                           return std::string(testing::vendor_label(std::get<0>(p.param))) + "Source" +
                                  testing::vendor_label(std::get<1>(p.param)) + "Tool";
                         });

TEST(TopicCliErrors, UnknownTopicIsAUsageError) {
  const CliRun r = pianola({"topic", "echo", "no/such/topic"}, Vendor::kCyclone);
  EXPECT_EQ(r.rc, 2);
}

TEST(TopicCliErrors, KnownListNeedsNoDds) {
  const CliRun r = pianola({"topic", "list", "--known", "--json"}, Vendor::kCyclone);
  ASSERT_EQ(r.rc, 0);
  EXPECT_NE(
      r.out.find(
          "\"topic\":\"pianola/transitions\",\"type\":\"pianola::wire::TransitionBatch\",\"qos\":\"transitions\""),
      std::string::npos)
      << r.out;
}

}  // namespace
}  // namespace pianola
