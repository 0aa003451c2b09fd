// common/dataset: RP1M++ shards written and read through real HDF5 files in a temporary directory.
#include "common/dataset/dataset.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <hdf5.h>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "common/dataset/sampler.h"
#include "common/dataset/summary.h"
#include "tests/common/dataset_helpers.h"
#include "tests/common/fleet_helpers.h"

namespace pianola::dataset {
namespace {

using testing::random_trajectories;
using testing::same_bits;
using testing::twinkle_info;

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

void expect_same(const Trajectory& a, const Trajectory& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.round, b.round);
  EXPECT_EQ(a.expert_acted, b.expert_acted);
  EXPECT_EQ(a.policy_version, b.policy_version);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_TRUE(same_bits(a.states, b.states)) << a.id;
  EXPECT_TRUE(same_bits(a.expert_actions, b.expert_actions)) << a.id;
  EXPECT_TRUE(same_bits(a.actions, b.actions)) << a.id;
  EXPECT_TRUE(same_bits(a.rewards, b.rewards)) << a.id;
  EXPECT_TRUE(same_bits(a.step_f1, b.step_f1)) << a.id;
  EXPECT_EQ(a.terminal, b.terminal);
  EXPECT_EQ(std::memcmp(&a.episode_return, &b.episode_return, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.f1, &b.f1, sizeof(float)), 0);
}

// A valid shard of `count` twinkle trajectories at dir/name.
std::string write_valid(const std::string& dir, const std::string& name, int count = 4, uint64_t seed = 1) {
  const std::string path = dir + "/" + name;
  const Status st = write_shard(path, twinkle_info(), random_trajectories(twinkle_info(), count, seed));
  EXPECT_TRUE(st.ok()) << st.message();
  return path;
}

TEST(Shard, RoundTripIsBitExact) {
  const std::string dir = testing::temp_dir("dataset");
  const ShardInfo info = twinkle_info();
  ASSERT_GT(info.clip.num_steps, 100u);
  const auto trajectories = random_trajectories(info, 5, 42);
  const std::string path = dir + "/twinkle.h5";
  const Status st = write_shard(path, info, trajectories);
  ASSERT_TRUE(st.ok()) << st.message();
  auto shard = read_shard(path);
  ASSERT_TRUE(shard.ok()) << shard.status().message();
  EXPECT_EQ(shard->path, path);
  ShardInfo expected = info;
  expected.pianola_version = build_version();
  EXPECT_TRUE(shard->info == expected);
  EXPECT_EQ(shard->info.song, info.song);  // notes, sustain and stretch: doubles bit for bit
  EXPECT_EQ(shard->info.config, info.config);
  EXPECT_EQ(shard->info.schema_version, kSchemaVersion);
  ASSERT_EQ(shard->trajectories.size(), trajectories.size());
  for (size_t i = 0; i < trajectories.size(); ++i) expect_same(shard->trajectories[i], trajectories[i]);
  EXPECT_TRUE(shard->trajectories[2].terminal);  // the short one
  EXPECT_EQ(testing::dir_names(dir), std::vector<std::string>{"twinkle.h5"});
}

TEST(Shard, ValidateNamesTheFieldAndIndex) {
  const ShardInfo info = twinkle_info();
  std::mt19937_64 rng(3);
  Trajectory t = testing::random_trajectory(info, rng, 10, 2, "x");
  EXPECT_TRUE(validate(info, t).ok());
  Trajectory bad = t;
  bad.actions[5] = 1.5f;
  EXPECT_TRUE(contains(validate(info, bad).message(), "trajectory 'x': actions[0][5] is 1.5, outside [-1, 1]"))
      << validate(info, bad).message();
  bad = t;
  bad.states.pop_back();
  EXPECT_TRUE(contains(validate(info, bad).message(), "states has 1814 values; expected 1815"));
  bad = t;
  bad.steps = static_cast<int>(info.clip.num_steps) + 1;
  EXPECT_TRUE(contains(validate(info, bad).message(), "steps is"));
  bad = t;
  bad.episode_return += 1;
  EXPECT_TRUE(contains(validate(info, bad).message(), "but the rewards sum to"));
  bad = t;
  bad.expert_acted = true;
  EXPECT_TRUE(contains(validate(info, bad).message(), "round 0 (and only round 0)"));
  ShardInfo bad_info = info;
  bad_info.config = {{"b", "1"}, {"a", "2"}};
  EXPECT_TRUE(contains(validate_info(bad_info).message(), "config keys are not sorted"));
  bad_info = info;
  bad_info.clip.num_steps += 1000;
  EXPECT_TRUE(contains(validate_info(bad_info).message(), "the clip does not fit the song"));
}

TEST(Shard, WriterRefusesAnInvalidTrajectoryAndWritesNothing) {
  const std::string dir = testing::temp_dir("dataset");
  auto trajectories = random_trajectories(twinkle_info(), 3, 5);
  trajectories[1].rewards[7] = NAN;
  const Status st = write_shard(dir + "/bad.h5", twinkle_info(), trajectories);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_TRUE(contains(st.message(), dir + "/bad.h5")) << st.message();
  EXPECT_TRUE(contains(st.message(), "trajectory 'dagger-twinkle-0/c0/1': rewards[7] is nan")) << st.message();
  EXPECT_TRUE(testing::dir_names(dir).empty());
  trajectories = random_trajectories(twinkle_info(), 3, 5);
  trajectories[2].id = trajectories[0].id;
  EXPECT_TRUE(contains(write_shard(dir + "/dup.h5", twinkle_info(), trajectories).message(), "share the id"));
  EXPECT_TRUE(contains(write_shard(dir + "/empty.h5", twinkle_info(), {}).message(), "no trajectories"));
  EXPECT_TRUE(testing::dir_names(dir).empty());
  EXPECT_EQ(write_shard(dir + "/nodir/x.h5", twinkle_info(), random_trajectories(twinkle_info(), 1, 1)).code(),
            ErrorCode::kInternal);
}

TEST(Shard, OverwriteLeavesNoTemporaryAndReadersSkipHiddenFiles) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "a.h5", 2, 1);
  write_valid(dir, "a.h5", 3, 2);  // over the existing one
  EXPECT_EQ(testing::dir_names(dir), std::vector<std::string>{"a.h5"});
  auto shard = read_shard(path);
  ASSERT_TRUE(shard.ok()) << shard.status().message();
  EXPECT_EQ(shard->trajectories.size(), 3u);
  // A stale temporary (a writer killed mid-write), a hidden directory and a nested shard.
  std::ofstream(dir + "/.a.h5.Xy12Zq.tmp") << "half a shard";
  std::ofstream(dir + "/.x.tmp") << "junk";
  std::filesystem::create_directories(dir + "/.cache");
  std::filesystem::copy_file(path, dir + "/.cache/hidden.h5");
  std::filesystem::create_directories(dir + "/clip1");
  write_valid(dir + "/clip1", "b.h5", 1, 3);
  std::ofstream(dir + "/notes.txt") << "not a shard";
  auto listed = list_shards(dir);
  ASSERT_TRUE(listed.ok()) << listed.status().message();
  EXPECT_EQ(*listed, (std::vector<std::string>{dir + "/a.h5", dir + "/clip1/b.h5"}));
  uint64_t duplicates = 0;
  auto loaded = load_shards({dir}, &duplicates);
  ASSERT_TRUE(loaded.ok()) << loaded.status().message();
  ASSERT_EQ(loaded->size(), 1u);  // b.h5's only trajectory has the id of a.h5's first, for the same clip
  EXPECT_EQ(duplicates, 1u);
  EXPECT_EQ((*loaded)[0].path, dir + "/a.h5");
  EXPECT_EQ(list_shards(dir + "/none").status().code(), ErrorCode::kNotFound);
  EXPECT_EQ(read_shard(dir + "/none.h5").status().code(), ErrorCode::kNotFound);
}

// A writer killed (SIGKILL) at random moments while it rewrites shards: every shard file that
// exists afterwards reads back whole; only hidden temporaries are left behind.
TEST(Shard, KillNineLeavesNoFileOrACompleteOne) {
  const std::string dir = testing::temp_dir("dataset");
  const ShardInfo info = twinkle_info();
  std::mt19937_64 rng(17);
  int killed_with_temporary = 0;
  for (int round = 0; round < 8; ++round) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int i = 0;; ++i) {
        const auto ts = random_trajectories(info, 2 + i % 3, static_cast<uint64_t>(round * 100 + i));
        if (!write_shard(dir + "/s" + std::to_string(i % 2) + ".h5", info, ts).ok()) ::_exit(3);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5 + rng() % 60));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself: " << status;
    auto listed = list_shards(dir);
    ASSERT_TRUE(listed.ok());
    for (const std::string& path : *listed) {
      auto shard = read_shard(path);
      EXPECT_TRUE(shard.ok()) << "round " << round << ": " << shard.status().message();
    }
    for (const std::string& name : testing::dir_names(dir)) {
      const bool shard = name == "s0.h5" || name == "s1.h5";
      const bool temporary = name[0] == '.' && name.ends_with(".tmp");
      EXPECT_TRUE(shard || temporary) << name;
      killed_with_temporary += temporary;
    }
    for (const std::string& name : testing::dir_names(dir))
      if (name[0] == '.') std::filesystem::remove(dir + "/" + name);
  }
  std::printf("killed mid-write (a temporary left) in %d of 8 rounds\n", killed_with_temporary);
}

TEST(Shard, MergeDeduplicatesById) {
  const std::string dir = testing::temp_dir("dataset");
  const ShardInfo info = twinkle_info();
  const auto all = random_trajectories(info, 4, 9);
  ASSERT_TRUE(write_shard(dir + "/a.h5", info, {all[0], all[1]}).ok());
  ASSERT_TRUE(write_shard(dir + "/b.h5", info, {all[1], all[2], all[3]}).ok());
  const Status st = merge_shards({dir + "/a.h5", dir + "/b.h5"}, dir + "/merged.h5");
  ASSERT_TRUE(st.ok()) << st.message();
  auto merged = read_shard(dir + "/merged.h5");
  ASSERT_TRUE(merged.ok()) << merged.status().message();
  ASSERT_EQ(merged->trajectories.size(), 4u);
  for (size_t i = 0; i < 4; ++i) expect_same(merged->trajectories[i], all[i]);
  // The same id with other contents is refused, naming both files.
  Trajectory changed = all[1];
  changed.rewards[0] += 1;
  changed.episode_return += 1;
  ASSERT_TRUE(write_shard(dir + "/c.h5", info, {changed}).ok());
  const Status conflict = merge_shards({dir + "/a.h5", dir + "/c.h5"}, dir + "/m2.h5");
  EXPECT_TRUE(contains(conflict.message(), "'dagger-twinkle-0/c0/1' is in " + dir + "/a.h5 and in " + dir + "/c.h5"))
      << conflict.message();
  ShardInfo other = info;
  other.job_id = "another-job";
  ASSERT_TRUE(write_shard(dir + "/d.h5", other, {all[3]}).ok());
  EXPECT_TRUE(contains(merge_shards({dir + "/a.h5", dir + "/d.h5"}, dir + "/m3.h5").message(), "in its job_id"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/m2.h5"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/m3.h5"));
}

// --- bad input: every error names the file and the problem ---

Status read_status(const std::string& path) {
  auto shard = read_shard(path);
  EXPECT_FALSE(shard.ok()) << path << " was read";
  return shard.ok() ? Status::success() : shard.status();
}

TEST(BadInput, TruncatedFile) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "good.h5");
  const std::string cut = dir + "/cut.h5";
  std::filesystem::copy_file(path, cut);
  std::filesystem::resize_file(cut, std::filesystem::file_size(path) / 2);
  const Status st = read_status(cut);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + cut + ": cannot open the HDF5 file: it is truncated or damaged"))
      << st.message();
  EXPECT_TRUE(contains(st.message(), "truncated file")) << st.message();  // HDF5's own reason
}

TEST(BadInput, NotAnHdf5File) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = dir + "/text.h5";
  std::ofstream(path) << "song,clip\ntwinkle,0\n";
  const Status st = read_status(path);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": not an HDF5 file")) << st.message();
}

TEST(BadInput, ForeignHdf5File) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = dir + "/robomimic.h5";
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Gclose(H5Gcreate2(f, "/data", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  H5Gclose(H5Gcreate2(f, "/mask", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  const hsize_t dims[2] = {4, 3};
  hid_t space = H5Screate_simple(2, dims, nullptr);
  H5Dclose(H5Dcreate2(f, "/data/obs", H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  H5Sclose(space);
  H5Fclose(f);
  const Status st = read_status(path);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": not a pianola RP1M++ shard")) << st.message();
  EXPECT_TRUE(contains(st.message(), "it holds data, mask")) << st.message();
}

TEST(BadInput, AnotherSchemaVersion) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "v2.h5");
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
  const uint32_t two = 2;
  ASSERT_GE(H5Awrite(a, H5T_NATIVE_UINT32, &two), 0);
  H5Aclose(a);
  H5Fclose(f);
  const Status st = read_status(path);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": schema version 2 (written by pianola " +
                                         std::string(build_version()) +
                                         "), but this build of pianola reads schema version 1"))
      << st.message();
  EXPECT_TRUE(contains(st.message(), "upgrade")) << st.message();
}

TEST(BadInput, InconsistentOffset) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "offsets.h5");
  testing::patch_1d<int64_t>(path, "/trajectories/start", 2, {5}, H5T_NATIVE_INT64);
  const Status st = read_status(path);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": /trajectories/start[2] is 5; trajectories are contiguous"))
      << st.message();
}

TEST(BadInput, NanValue) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "nan.h5");
  const uint32_t n0 = twinkle_info().clip.num_steps;  // trajectory 1 starts at row n0
  testing::patch_1d<float>(path, "/steps/reward", n0 + 3, {NAN}, H5T_NATIVE_FLOAT);
  const Status st = read_status(path);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": trajectory 1 (rows " + std::to_string(n0) + ".."))
      << st.message();
  EXPECT_TRUE(contains(st.message(), "rewards[3] is nan; values must be finite")) << st.message();
}

TEST(BadInput, MissingDatasetAndDamagedChunk) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "missing.h5");
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(H5Ldelete(f, "/steps/f1", H5P_DEFAULT), 0);
  H5Fclose(f);
  Status st = read_status(path);
  EXPECT_TRUE(contains(st.message(), "reading " + path + ": missing dataset /steps/f1")) << st.message();
  // Flip bytes in the middle of the file (inside a compressed chunk of /steps/state, the largest
  // dataset): the chunk's Fletcher32 checksum or the decompression catches it.
  const std::string damaged = write_valid(dir, "damaged.h5");
  std::fstream io(damaged, std::ios::in | std::ios::out | std::ios::binary);
  io.seekp(static_cast<std::streamoff>(std::filesystem::file_size(damaged) / 3));
  io.write("\x55\xAA\x55\xAA\x55\xAA\x55\xAA", 8);
  io.close();
  st = read_status(damaged);
  EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
  EXPECT_TRUE(contains(st.message(), "reading " + damaged + ": ")) << st.message();
}

// --- the sampler ---

Result<WindowSampler> sampler_of(const std::string& path, const WindowOptions& options) {
  auto shard = read_shard(path);
  if (!shard.ok()) return shard.status();
  std::vector<Shard> shards;
  shards.push_back(std::move(*shard));
  return WindowSampler::create(std::move(shards), options);
}

TEST(Sampler, RebuildsTheGoalWindowAndState) {
  const std::string dir = testing::temp_dir("dataset");
  auto sampler = sampler_of(write_valid(dir, "s.h5"), {2, 4, 11});
  ASSERT_TRUE(sampler.ok()) << sampler.status().message();
  ASSERT_EQ(sampler->obs_dim(), kObservationDim);
  const ShardInfo info = twinkle_info();
  auto goals = music::clip_trajectory(info.song, info.clip);
  ASSERT_TRUE(goals.ok());
  WindowBatch batch;
  sampler->sample(64, batch);
  std::vector<float> goal(kGoalDim);
  int nonzero_goals = 0;
  for (int b = 0; b < batch.size; ++b) {
    const StepRef ref = batch.steps[b];
    const Trajectory& t = sampler->shards()[ref.shard].trajectories[ref.trajectory];
    for (int k = 0; k < 2; ++k) {  // observations t-1 (clamped) and t
      const int step = std::max(ref.step - 1 + k, 0);
      music::goal_window(*goals, step, goal);
      const float* obs = batch.obs.data() + (b * 2 + k) * kObservationDim;
      ASSERT_EQ(std::memcmp(obs, goal.data(), kGoalDim * sizeof(float)), 0) << "step " << step;
      ASSERT_EQ(std::memcmp(obs + kGoalDim, t.states.data() + step * kStateDim, kStateDim * sizeof(float)), 0);
      nonzero_goals += std::count(goal.begin(), goal.end(), 1.f) > 0;
    }
    for (int k = 0; k < 4; ++k) {
      const int step = std::clamp(ref.step - 1 + k, 0, t.steps - 1);
      ASSERT_EQ(std::memcmp(batch.actions.data() + (b * 4 + k) * kActionDim,
                            t.expert_actions.data() + step * kActionDim, kActionDim * sizeof(float)),
                0);
    }
  }
  EXPECT_GT(nonzero_goals, 64);  // the windows show notes: the comparison is not of zeros
}

// A 3-step trajectory whose state and expert action say their step: s_t = t, a_t = t / 10.
TEST(Sampler, PadsHorizonsByReplicatingTheEdges) {
  const std::string dir = testing::temp_dir("dataset");
  const ShardInfo info = twinkle_info();
  Trajectory t;
  t.id = "tiny";
  t.round = 1;
  t.steps = 3;
  for (int s = 0; s <= 3; ++s) t.states.insert(t.states.end(), info.state_dim, static_cast<float>(s));
  for (int s = 0; s < 3; ++s) {
    t.expert_actions.insert(t.expert_actions.end(), info.action_dim, s / 10.f);
    t.actions.insert(t.actions.end(), info.action_dim, 0.f);
    t.rewards.push_back(0);
    t.step_f1.push_back(1);
  }
  t.f1 = 1;
  ASSERT_TRUE(write_shard(dir + "/tiny.h5", info, {t}).ok());
  auto sampler = sampler_of(dir + "/tiny.h5", {2, 4, 0});
  ASSERT_TRUE(sampler.ok()) << sampler.status().message();
  std::vector<float> obs(2 * kObservationDim), actions(4 * kActionDim);
  auto window = [&](int step, std::vector<int> want_obs, std::vector<int> want_actions) {
    sampler->window({0, 0, step}, obs, actions);
    for (int k = 0; k < 2; ++k) EXPECT_EQ(obs[k * kObservationDim + kGoalDim], want_obs[k]) << step << " obs " << k;
    for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(actions[k * kActionDim], want_actions[k] / 10.f) << step << " " << k;
  };
  window(0, {0, 0}, {0, 0, 1, 2});  // the observation before the start is s_0; actions t-1..t+2
  window(1, {0, 1}, {0, 1, 2, 2});
  window(2, {1, 2}, {1, 2, 2, 2});  // the actions after the end repeat the last one
  auto longer = sampler_of(dir + "/tiny.h5", {3, 6, 0});
  ASSERT_TRUE(longer.ok());
  obs.resize(3 * kObservationDim);
  actions.resize(6 * kActionDim);
  longer->window({0, 0, 1}, obs, actions);
  EXPECT_EQ(obs[kGoalDim], 0);
  EXPECT_EQ(obs[kObservationDim + kGoalDim], 0);
  EXPECT_EQ(obs[2 * kObservationDim + kGoalDim], 1);
  EXPECT_FLOAT_EQ(actions[5 * kActionDim], 0.2f);
}

TEST(Sampler, SameSeedSameSamplesAndEveryStepOncePerEpoch) {
  const std::string dir = testing::temp_dir("dataset");
  const std::string path = write_valid(dir, "seed.h5", 3);
  auto a = sampler_of(path, {2, 4, 5});
  auto b = sampler_of(path, {2, 4, 5});
  auto c = sampler_of(path, {2, 4, 6});
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  WindowBatch x, y, z;
  a->sample(100, x);
  b->sample(100, y);
  c->sample(100, z);
  EXPECT_EQ(x.steps, y.steps);
  EXPECT_TRUE(same_bits(x.obs, y.obs));
  EXPECT_TRUE(same_bits(x.actions, y.actions));
  EXPECT_NE(x.steps, z.steps);
  // One epoch visits every step exactly once; the next is another order.
  auto d = sampler_of(path, {2, 4, 5});
  ASSERT_TRUE(d.ok());
  const uint64_t n = d->num_steps();
  std::set<std::tuple<uint32_t, uint32_t, int>> seen;
  WindowBatch one;
  for (uint64_t i = 0; i < n; ++i) {
    d->sample(1, one);
    seen.insert({one.steps[0].shard, one.steps[0].trajectory, one.steps[0].step});
  }
  EXPECT_EQ(seen.size(), n);
  EXPECT_EQ(d->epoch(), 0u);
  d->sample(1, one);
  EXPECT_EQ(d->epoch(), 1u);
}

TEST(Sampler, StepIteratorWalksEveryStepWithNextObservations) {
  const std::string dir = testing::temp_dir("dataset");
  auto shards = load_shards({write_valid(dir, "it.h5", 3)});
  ASSERT_TRUE(shards.ok()) << shards.status().message();
  auto it = StepIterator::create(*shards);
  ASSERT_TRUE(it.ok());
  auto goals = clip_goals(twinkle_info());
  ASSERT_TRUE(goals.ok());
  uint64_t visited = 0;
  std::vector<float> want(kObservationDim);
  while (it->next()) {
    const Trajectory& t = it->trajectory();
    observation(*goals, twinkle_info(), t, it->step() + 1, want);
    ASSERT_TRUE(same_bits(std::vector<float>(it->next_obs().begin(), it->next_obs().end()), want));
    observation(*goals, twinkle_info(), t, it->step(), want);
    ASSERT_TRUE(same_bits(std::vector<float>(it->obs().begin(), it->obs().end()), want));
    // The oracle: the goal window of the step (the terminal observation repeats the last step's).
    std::vector<float> goal(kGoalDim);
    music::goal_window(*goals, std::min(it->step() + 1, t.steps - 1), goal);
    ASSERT_EQ(std::memcmp(it->next_obs().data(), goal.data(), kGoalDim * sizeof(float)), 0) << it->step();
    ++visited;
  }
  uint64_t steps = 0;
  for (const auto& t : (*shards)[0].trajectories) steps += static_cast<uint64_t>(t.steps);
  EXPECT_EQ(visited, steps);
  EXPECT_FALSE(it->next());
}

TEST(Summary, CountsAndF1Distribution) {
  const std::string dir = testing::temp_dir("dataset");
  write_valid(dir, "a.h5", 4, 1);
  ASSERT_TRUE(write_shard(dir + "/b.h5", twinkle_info(), random_trajectories(twinkle_info(), 2, 2, "other/")).ok());
  auto s = summarize({dir});
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->shards, 2u);
  EXPECT_EQ(s->trajectories, 6u);
  EXPECT_EQ(s->songs, 1u);
  EXPECT_EQ(s->clips, 1u);
  EXPECT_EQ(s->expert_trajectories, 4u);
  EXPECT_EQ(s->rounds.at(0), 4u);
  EXPECT_EQ(s->f1.count, 6u);
  EXPECT_LE(s->f1.min, s->f1.median);
  EXPECT_LE(s->f1.median, s->f1.max);
  EXPECT_FLOAT_EQ(static_cast<float>(s->expert_f1.mean), 0.8125f);
  EXPECT_GT(s->bytes, 0u);
  EXPECT_TRUE(contains(summary_json(*s), "\"trajectories\":6"));
}

}  // namespace
}  // namespace pianola::dataset
