// `pianola env info` and `pianola bench env` as a user runs them: the real binary, its output.
#include <chrono>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/process.h"
#include "tests/common/fleet_helpers.h"

namespace pianola {
namespace {

struct CliRun {
  int rc = -1;
  std::string out;
};

// stdout captured; stderr appended to `log` when given.
CliRun pianola(std::vector<std::string> args, const std::string& log = "") {
  std::vector<std::string> argv = {PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  auto child = ChildProcess::spawn(argv, {{}, true, log});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  if (!child.ok()) return r;
  r.out = child->read_stdout();
  r.rc = child->wait(std::chrono::seconds(120)).value_or(-1);
  return r;
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(EnvInfo, NamesTheBroadphaseAndActuationInUse) {
  const CliRun json = pianola({"env", "info", "--json"});
  ASSERT_EQ(json.rc, 0) << json.out;
  EXPECT_TRUE(has(json.out, "\"observation\":1144,\"action\":39")) << json.out;
  EXPECT_TRUE(has(json.out, "\"broadphase\":\"pianola (256-pair pool)\"")) << json.out;
  EXPECT_TRUE(has(json.out, "\"actuation\":\"sparse (46 moment nonzeros of 5092)\"")) << json.out;
  const CliRun text = pianola({"env", "info"});
  ASSERT_EQ(text.rc, 0) << text.out;
  EXPECT_TRUE(has(text.out, "actuation: sparse (46 moment nonzeros of 5092)")) << text.out;
}

TEST(BenchEnv, ReportsWhichPipelineRanAndRejectsAnUnknownActuation) {
  const CliRun dense = pianola({"bench", "env", "--seconds", "0.3", "--actuation", "mujoco", "--json"});
  ASSERT_EQ(dense.rc, 0) << dense.out;
  EXPECT_TRUE(has(dense.out, "\"actuation\":\"mujoco\"")) << dense.out;
  EXPECT_TRUE(has(dense.out, "\"broadphase\":\"pianola\"")) << dense.out;
  EXPECT_TRUE(has(dense.out, "\"raw_round_min\":")) << dense.out;
  const CliRun sparse = pianola({"bench", "env", "--seconds", "0.3", "--broadphase", "mujoco", "--json"});
  ASSERT_EQ(sparse.rc, 0) << sparse.out;
  EXPECT_TRUE(has(sparse.out, "\"actuation\":\"sparse\"")) << sparse.out;
  EXPECT_TRUE(has(sparse.out, "\"broadphase\":\"mujoco\"")) << sparse.out;
  const std::string log = testing::temp_dir("log") + "/stderr";
  const CliRun bad = pianola({"bench", "env", "--actuation", "dense"}, log);
  EXPECT_NE(bad.rc, 0);
  const std::string err = testing::read_text(log);
  EXPECT_TRUE(has(err, "--actuation must be sparse or mujoco")) << err;
}

}  // namespace
}  // namespace pianola
