// `pianola dataset inspect | export` as the real binary, and an exported file read by python3-h5py.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "common/dataset/dataset.h"
#include "common/dataset/sampler.h"
#include "common/process.h"
#include "tests/common/dataset_helpers.h"
#include "tests/common/fleet_helpers.h"

namespace pianola::dataset {
namespace {

struct CliRun {
  int rc = -1;
  std::string out, err;
};

CliRun pianola_dataset(const std::vector<std::string>& args, const std::string& dir) {
  std::vector<std::string> argv = {PIANOLA_BINARY, "dataset"};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string log = dir + "/stderr.txt";
  std::filesystem::remove(log);
  auto child = ChildProcess::spawn(argv, {{}, true, log});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  if (!child.ok()) return r;
  r.out = child->read_stdout();
  r.rc = child->wait(std::chrono::seconds(60)).value_or(-1);
  r.err = testing::read_text(log);
  return r;
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Two shards of the twinkle clip in dir/data: 3 + 2 trajectories.
std::string write_dataset(const std::string& dir) {
  const std::string data = dir + "/data";
  std::filesystem::create_directories(data + "/twinkle");
  const ShardInfo info = testing::twinkle_info();
  EXPECT_TRUE(write_shard(data + "/twinkle/0.h5", info, testing::random_trajectories(info, 3, 1, "job/a/")).ok());
  EXPECT_TRUE(write_shard(data + "/twinkle/1.h5", info, testing::random_trajectories(info, 2, 2, "job/b/")).ok());
  return data;
}

TEST(Cli, InspectJsonCountsADataset) {
  const std::string dir = testing::temp_dir("dataset-cli");
  const std::string data = write_dataset(dir);
  CliRun r = pianola_dataset({"inspect", data, "--json"}, dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["shards"], 2);
  EXPECT_EQ(j["trajectories"], 5);
  const int n = static_cast<int>(testing::twinkle_info().clip.num_steps);
  EXPECT_EQ(j["steps"], 4 * n + n / 2);  // trajectory 2 of the first shard is half as long
  EXPECT_EQ(j["songs"], 1);
  EXPECT_EQ(j["clips"], 1);
  EXPECT_EQ(j["rounds"]["0"], 4);
  EXPECT_EQ(j["rounds"]["1"], 1);
  EXPECT_EQ(j["f1"]["count"], 5);
  EXPECT_EQ(j["per_clip"][0]["title"], "twinkle");
  EXPECT_NEAR(j["expert_f1"]["mean"].get<double>(), 0.8125, 1e-6);
  EXPECT_GT(j["bytes"].get<uint64_t>(), 0u);
  CliRun text = pianola_dataset({"inspect", data}, dir);
  ASSERT_EQ(text.rc, 0) << text.err;
  EXPECT_TRUE(contains(text.out, "trajectories  5")) << text.out;
}

TEST(Cli, InspectOfATruncatedFileFailsNamingIt) {
  const std::string dir = testing::temp_dir("dataset-cli");
  const std::string data = write_dataset(dir);
  const std::string cut = data + "/twinkle/1.h5";
  std::filesystem::resize_file(cut, std::filesystem::file_size(cut) - 1000);
  CliRun r = pianola_dataset({"inspect", data, "--json"}, dir);
  EXPECT_EQ(r.rc, 1);
  EXPECT_TRUE(contains(r.err, "reading " + cut + ": ")) << r.err;
  EXPECT_TRUE(contains(r.err, "truncated")) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(Cli, UsageErrorsListWhatIsKnown) {
  const std::string dir = testing::temp_dir("dataset-cli");
  CliRun r = pianola_dataset({"frobnicate", dir}, dir);
  EXPECT_EQ(r.rc, 2);
  EXPECT_TRUE(contains(r.err, "unknown verb 'frobnicate'; the verbs are: inspect, export, record")) << r.err;
  r = pianola_dataset({"record"}, dir);  // the recorder's verb, added at the front door
  EXPECT_EQ(r.rc, 2);
  EXPECT_TRUE(contains(r.err, "give one directory to record into")) << r.err;
  r = pianola_dataset({"export", dir, "--out", dir + "/x.h5", "--obs-layout", "keys"}, dir);
  EXPECT_EQ(r.rc, 2);
  EXPECT_TRUE(contains(r.err, "--obs-layout 'keys' is not known")) << r.err;
  r = pianola_dataset({"inspect", dir + "/missing"}, dir);
  EXPECT_EQ(r.rc, 1);
  EXPECT_TRUE(contains(r.err, dir + "/missing: no such file or directory")) << r.err;
}

// The interpreter that has h5py: Debian's (python3-h5py), else the first python3 on PATH.
std::string python_with_h5py() {
  for (const char* p : {"/usr/bin/python3", "python3"}) {
    const std::string cmd = std::string(p) + " -c 'import h5py, numpy' >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return p;
  }
  return "";
}

std::string run_capture(const std::string& cmd) {
  std::string out;
  std::FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  ::pclose(p);
  return out;
}

std::vector<uint32_t> bits_of(std::span<const float> v) {
  std::vector<uint32_t> out(v.size());
  std::memcpy(out.data(), v.data(), v.size() * sizeof(float));
  return out;
}

TEST(Cli, ExportIsReadByH5pyWithTheSameValues) {
  const std::string python = python_with_h5py();
  if (python.empty()) GTEST_SKIP() << "neither /usr/bin/python3 nor python3 imports h5py (apt install python3-h5py)";
  const std::string dir = testing::temp_dir("dataset-cli");
  const std::string data = write_dataset(dir), out = dir + "/robomimic.h5";
  CliRun r = pianola_dataset({"export", data, "--out", out}, dir);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "exported 5 demos")) << r.out;
  const std::string script = std::string(PIANOLA_TEST_SOURCE_DIR) + "/common/dataset_h5py_read.py";
  const std::string text = run_capture(python + " " + script + " " + out + " demo_1 3 5");
  ASSERT_FALSE(text.empty()) << "the h5py script printed nothing";
  const auto j = nlohmann::json::parse(text);

  // pianola's own reader: demo_1 is the first shard's second trajectory.
  auto shard = read_shard(data + "/twinkle/0.h5");
  ASSERT_TRUE(shard.ok()) << shard.status().message();
  const Trajectory& t = shard->trajectories[1];
  auto goals = clip_goals(shard->info);
  ASSERT_TRUE(goals.ok());
  std::vector<float> obs(kObservationDim), next(kObservationDim);
  observation(*goals, shard->info, t, 3, obs);
  observation(*goals, shard->info, t, 4, next);
  EXPECT_EQ(j["demos"], 5);
  EXPECT_EQ(j["num_samples"], t.steps);
  EXPECT_EQ(j["id"], t.id);
  EXPECT_EQ(j["obs_shape"], (std::vector<int>{t.steps, kObservationDim}));
  EXPECT_EQ(j["obs"].get<std::vector<uint32_t>>(), bits_of(obs));
  EXPECT_EQ(j["next_obs"].get<std::vector<uint32_t>>(), bits_of(next));
  EXPECT_EQ(j["actions"].get<std::vector<uint32_t>>(),
            bits_of(std::span<const float>(t.expert_actions).subspan(5 * kActionDim, kActionDim)));
  EXPECT_EQ(j["executed_actions"].get<std::vector<uint32_t>>(),
            bits_of(std::span<const float>(t.actions).subspan(5 * kActionDim, kActionDim)));
  EXPECT_EQ(j["rewards"].get<std::vector<uint32_t>>(), bits_of(t.rewards));
  std::vector<int> dones(static_cast<size_t>(t.steps), 0);
  dones.back() = 1;
  EXPECT_EQ(j["dones"].get<std::vector<int>>(), dones);
  const int n = static_cast<int>(shard->info.clip.num_steps);
  EXPECT_EQ(j["total"], 4 * n + n / 2);
  EXPECT_EQ(j["obs_dim"], kObservationDim);
  EXPECT_EQ(j["hand"], "shadow_e3m5");
  EXPECT_EQ(j["clips"], 1);
  EXPECT_NEAR(j["expert_f1"].get<double>(), 0.8125, 1e-7);
}

}  // namespace
}  // namespace pianola::dataset
