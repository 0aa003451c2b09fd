// Learning in CI: `pianola train` on the easiest built-in task (middle_c: one note held for a
// second) must reach an evaluation F1 that the untrained policy cannot. The untrained policy is
// measured in the same test (`pianola eval` of a checkpoint written before any update), so the
// margin is shown in the output of every run.
//
// Measured on the 2-core dev VM (Haswell kernel, as CI): the untrained policy's F1 is 0.000 and a
// small network (64 x 2, batch 64, 1000 warm-up steps, ratio 1) passes 0.5 after 11-12k updates
// (75-80 s), best 0.92 by 15k; its evaluation F1 then swings between 0.1 and 0.8 from one
// evaluation to the next, so the bar is on the best evaluation the learner saw (the stop condition
// --target-f1), and the run must reach it within 30k updates.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "common/process.h"
#include "tests/common/fleet_helpers.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr double kBar = 0.5;  // evaluation F1 a trained specialist must reach; untrained: 0
constexpr const char* kNet =
    "droq.hidden=64,droq.layers=2,droq.batch_size=64,droq.warmup_steps=1000,droq.updates_per_step=1";

double number_after(const std::string& text, const std::string& key) {
  const auto p = text.rfind("\"" + key + "\":");
  if (p == std::string::npos) return -1;
  return std::stod(text.substr(p + key.size() + 3));
}

std::string text_after(const std::string& text, const std::string& key) {
  const auto p = text.find("\"" + key + "\":\"");
  if (p == std::string::npos) return "";
  const auto b = p + key.size() + 4;
  return text.substr(b, text.find('"', b) - b);
}

// `pianola eval` of a checkpoint on middle_c: its F1.
double eval_f1(const std::string& ckpt) {
  auto e =
      ChildProcess::spawn({PIANOLA_BINARY, "eval", "--ckpt", ckpt, "--builtin", "middle_c", "--json"}, {{}, true, {}});
  EXPECT_TRUE(e.ok()) << e.status().message();
  if (!e.ok()) return -1;
  const std::string out = e->read_stdout();
  EXPECT_EQ(e->wait(120s).value_or(-1), 0) << out;
  return number_after(out, "f1");
}

TEST(Learning, ASpecialistPassesABarTheUntrainedPolicyCannotReach) {
  const std::string out = testing::temp_dir("learning");
  // The untrained policy: a run whose budget (1 env step) ends before its first update checkpoints
  // the initial weights.
  ChildProcess untrained = testing::spawn_pianola({"train", "--builtin", "middle_c", "--out", out + "/untrained",
                                                   "--actors", "1", "--steps", "1", "--target-f1", "0", "--set", kNet},
                                                  true);
  const std::string u = untrained.read_stdout();
  ASSERT_EQ(untrained.wait(120s).value_or(-1), 0) << u;
  EXPECT_EQ(number_after(u, "updates"), 0) << u;
  const std::string u_ckpt = text_after(u, "checkpoint");
  ASSERT_TRUE(fs::exists(u_ckpt)) << u;
  const double f1_untrained = eval_f1(u_ckpt);

  ChildProcess train = testing::spawn_pianola(
      {"train", "--builtin", "middle_c", "--out", out + "/trained", "--actors", "1", "--steps", "10000000", "--updates",
       "30000", "--target-f1", std::to_string(kBar), "--eval-every", "2", "--set", kNet},
      true);
  const std::string report = train.read_stdout();
  const int rc = train.wait(560s).value_or(-1);
  const double best = number_after(report, "best_eval_f1");
  std::printf(
      "learning: untrained eval F1 %.3f; trained best eval F1 %.3f after %.0f updates (%.0f env steps); bar %.2f\n",
      f1_untrained, best, number_after(report, "updates"), number_after(report, "env_steps"), kBar);
  EXPECT_LT(f1_untrained, kBar / 2) << "the untrained policy must stay well below the bar";
  EXPECT_EQ(rc, 0) << report;
  EXPECT_EQ(text_after(report, "outcome"), "succeeded") << report;
  EXPECT_GE(best, kBar) << report;
  EXPECT_NEAR(number_after(report, "updates_per_env_step"), 1.0, 0.1) << "the ratio is held: " << report;
  fs::remove_all(out);
}

}  // namespace
}  // namespace pianola
