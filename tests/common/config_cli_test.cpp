// A bad job config stops `pianola train`, `pianola learner` and `pianola up` up front: exit code 2
// (not a signal), one line on stderr naming the key, and nothing started — no child process, nothing
// written under --out. The real binaries, as a user runs them.
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/process.h"
#include "tests/common/fleet_helpers.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int rc = -1;
  std::string out, err;
};

CliRun pianola(std::vector<std::string> args, const std::string& dir) {
  const std::string log = dir + "/../" + fs::path(dir).filename().string() + ".stderr";
  fs::remove(log);
  std::vector<std::string> argv = {PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  const auto dds = testing::dds_flags();
  argv.insert(argv.end(), dds.begin(), dds.end());
  auto child = ChildProcess::spawn(argv, {{}, true, log});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  if (!child.ok()) return r;
  r.out = child->read_stdout();
  r.rc = child->wait(std::chrono::seconds(60)).value_or(-1);
  r.err = testing::read_text(log);
  fs::remove(log);
  return r;
}

// Processes whose command line mentions `text` (our children would carry the --out directory).
std::vector<std::string> processes_mentioning(const std::string& text) {
  std::vector<std::string> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator("/proc", ec)) {
    const std::string pid = entry.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = testing::read_text(entry.path().string() + "/cmdline");
    for (char& c : cmdline)
      if (c == '\0') c = ' ';
    if (cmdline.find(text) != std::string::npos) found.push_back(pid + ": " + cmdline);
  }
  return found;
}

struct BadSetting {
  std::string set;    // the --set argument
  std::string key;    // the key the one line must name
  std::string error;  // the message after "pianola <command>: "
};

const std::vector<BadSetting>& bad_settings() {
  static const std::vector<BadSetting> kBad = {
      {"drq.lr=5", "drq.lr",
       "config key 'drq.lr' has an unknown prefix 'drq.' (did you mean 'droq.'? known prefixes: scene., task., "
       "learner., droq., bc., dagger., job.)"},
      {"scene.hand= x", "scene.hand", "config key 'scene.hand' = ' x': expected one of shadow_e3m5"},
      {"task.energy_coef=inf", "task.energy_coef",
       "config key 'task.energy_coef' = 'inf': expected a finite decimal number >= 0"},
      {"droq.replay_capacity=1e12", "droq.replay_capacity",
       "config key 'droq.replay_capacity' = '1e12': expected a whole number in [1, 100000000]"},
      {"bc.label_clip=inf", "bc.label_clip",
       "config key 'bc.label_clip' = 'inf': expected a finite decimal number in (0, 1)"},
  };
  return kBad;
}

void expect_refused(const std::string& command, const std::vector<std::string>& args, const BadSetting& bad,
                    const std::string& dir) {
  SCOPED_TRACE(command + " --set '" + bad.set + "'");
  const auto t0 = std::chrono::steady_clock::now();
  const CliRun r = pianola(args, dir);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.rc, 2) << r.err;  // a usage error; 128 + signal had it aborted
  EXPECT_EQ(r.err, "pianola " + command + ": " + bad.error + "\n");
  EXPECT_NE(r.err.find("'" + bad.key + "'"), std::string::npos) << r.err;
  EXPECT_EQ(r.out, "");
  EXPECT_TRUE(fs::is_empty(dir)) << "something was written under " << dir;
  const auto left = processes_mentioning(dir);
  EXPECT_TRUE(left.empty()) << left.front();
  // Refused before any DDS discovery or MuJoCo work: well under the seconds either takes.
  EXPECT_LT(seconds, 20.0);
}

TEST(ConfigCli, TrainRefusesABadSettingBeforeStartingAnything) {
  for (const BadSetting& bad : bad_settings()) {
    const std::string dir = testing::temp_dir("train");
    expect_refused(
        "train", {"train", "--builtin", "middle_c", "--out", dir, "--steps", "100", "--actors", "1", "--set", bad.set},
        bad, dir);
    fs::remove_all(dir);
  }
}

TEST(ConfigCli, LearnerRefusesABadSettingBeforeStartingAnything) {
  for (const BadSetting& bad : bad_settings()) {
    const std::string dir = testing::temp_dir("learner");
    expect_refused("learner", {"learner", "--builtin", "middle_c", "--out", dir, "--steps", "100", "--set", bad.set},
                   bad, dir);
    fs::remove_all(dir);
  }
}

TEST(ConfigCli, ScheduledLearnerUpAndAgentRefuseABadSetting) {
  const BadSetting& bad = bad_settings()[0];
  std::string dir = testing::temp_dir("scheduled");
  expect_refused("learner", {"learner", "--scheduler", "--out", dir, "--set", bad.set}, bad, dir);
  fs::remove_all(dir);
  dir = testing::temp_dir("up");
  expect_refused("up", {"up", "--out", dir, "--steps", "100", "--set", bad.set}, bad, dir);
  fs::remove_all(dir);
  dir = testing::temp_dir("agent");
  expect_refused("agent", {"agent", "--learners", "1", "--actors", "0", "--out", dir, "--set", bad.set}, bad, dir);
  fs::remove_all(dir);
}

TEST(ConfigCli, AConfigFileAndTheShortFlagsAreCheckedTheSameWay) {
  const std::string dir = testing::temp_dir("file");
  const std::string file = dir + "/../" + fs::path(dir).filename().string() + ".conf";
  {
    std::FILE* f = std::fopen(file.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("# a job's settings\ndroq.batch_size = 128\ndroq.hiden = 64\n", f);
    std::fclose(f);
  }
  BadSetting typo{"", "droq.hiden",
                  "unknown config key 'droq.hiden' (did you mean 'droq.hidden'? droq. keys: hidden, layers, dropout, "
                  "layer_norm, num_critics, lr, adam_beta1, adam_beta2, adam_eps, weight_decay, batch_size, discount, "
                  "tau, init_temperature, target_entropy_per_action, log_std_min, log_std_max, warmup_steps, "
                  "replay_capacity, updates_per_step, threads, cuda)"};
  expect_refused("train", {"train", "--builtin", "middle_c", "--out", dir, "--steps", "100", "--config", file}, typo,
                 dir);
  BadSetting reward{"", "task.reward", "config key 'task.reward' = 'otx': expected one of ot, none"};
  expect_refused("learner", {"learner", "--builtin", "middle_c", "--out", dir, "--reward", "otx"}, reward, dir);
  BadSetting job{"", "job.step_budget",
                 "config key 'job.step_budget' is not a job setting: job. keys belong to the scheduler, which sends "
                 "them with each lease (give --steps or --target-f1 instead)"};
  expect_refused("train", {"train", "--builtin", "middle_c", "--out", dir, "--set", "job.step_budget=5"}, job, dir);
  fs::remove(file);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace pianola
