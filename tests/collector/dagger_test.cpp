// DAgger collection end to end with real processes over loopback DDS and real HDF5 files: a
// specialist's checkpoint served by `pianola ckpt serve` is the expert, `pianola learner
// --expert-job` trains the student, `pianola collector` collects, `pianola dataset record` writes
// the shards. Relabelling is checked exactly against the expert run on the rebuilt observations;
// collectors, the student's learner and the recorder are killed with SIGKILL mid-collection and
// nothing is recorded twice or corrupted; an expert below the floor and corrupt experts are refused.
#include <algorithm>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <signal.h>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/dataset/dataset.h"
#include "common/dataset/sampler.h"
#include "common/dds/topics.h"
#include "common/music/builtin.h"
#include "common/music/trajectory.h"
#include "common/policy/registry.h"
#include "common/process.h"
#include "common/sha256.h"
#include "tests/common/fleet_helpers.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::temp_dir;

constexpr const char* kSmallBc = "bc.hidden=32,bc.layers=2,bc.batch_size=16";

std::string test_name() { return ::testing::UnitTest::GetInstance()->current_test_info()->name(); }

ChildProcess spawn(std::vector<std::string> args, bool capture = false, const std::string& log = "") {
  return testing::spawn_pianola(std::move(args), capture, log);
}

// An untrained-but-real specialist of middle_c: a learner that stops after a few hundred env steps
// (it writes its checkpoint), fed by one actor. Returns the checkpoint directory.
std::string make_expert(const std::string& job) {
  const std::string dir = temp_dir("expert");
  ChildProcess learner = spawn({"learner", "--builtin", "middle_c", "--job", job, "--out", dir, "--steps", "300",
                                "--set", std::string(testing::kSmallDroq) + ",droq.warmup_steps=50"},
                               true);
  ChildProcess actor = spawn({"actor", "--job", job, "--job-wait", "30"});
  const std::string report = learner.read_stdout();
  EXPECT_EQ(learner.wait(60s).value_or(-1), 0) << report;
  actor.signal(SIGINT);
  (void)actor.wait(20s);
  return dir;
}

// The newest checkpoint file of `job` in `dir`.
std::string newest_checkpoint(const std::string& dir, const std::string& job) {
  std::string best;
  uint64_t best_v = 0;
  for (const auto& e : fs::directory_iterator(fs::path(dir) / job)) {
    const auto v = checkpoint_file_version(e.path().filename().string());
    if (v && *v >= best_v) best_v = *v, best = e.path().string();
  }
  return best;
}

// What the test hears on the bus: finished trajectories (first sends) and the recorder's receipts.
class Watch {
 public:
  explicit Watch(const std::string& job) : job_(job), bus_(testing::open_bus(Vendor::kCyclone, "watch")) {
    SubscribeOptions<LabelledSteps> so;
    so.want = [this](const LabelledSteps& c) { return c.job_id == job_; };
    steps_ = std::move(bus_->subscribe<LabelledSteps>(
                               topics::kLabelledSteps,
                               [this](const LabelledSteps& c) {
                                 std::lock_guard lock(mu_);
                                 if (c.last && !c.resent) finished_[c.trajectory_id] = c.collector_id;
                               },
                               so)
                           .value());
    SubscribeOptions<DatasetAck> ao;
    ao.want = [this](const DatasetAck& a) { return a.job_id == job_; };
    acks_ = std::move(bus_->subscribe<DatasetAck>(
                              topics::kDatasetAcks,
                              [this](const DatasetAck& a) {
                                std::lock_guard lock(mu_);
                                acked_.insert(a.trajectory_ids.begin(), a.trajectory_ids.end());
                                recorded_ = std::max<uint64_t>(recorded_, a.trajectories);
                              },
                              ao)
                          .value());
  }
  uint64_t recorded() {
    std::lock_guard lock(mu_);
    return recorded_;
  }
  size_t finished() {
    std::lock_guard lock(mu_);
    return finished_.size();
  }
  // Trajectories finished by collectors other than `except` that no ack named yet.
  std::vector<std::string> unacked(const std::set<std::string>& except) {
    std::lock_guard lock(mu_);
    std::vector<std::string> out;
    for (const auto& [id, collector] : finished_)
      if (!except.contains(collector) && !acked_.contains(id)) out.push_back(id);
    return out;
  }
  std::set<std::string> acked() {
    std::lock_guard lock(mu_);
    return acked_;
  }

 private:
  std::string job_;
  std::unique_ptr<Bus> bus_;
  std::mutex mu_;
  std::map<std::string, std::string> finished_;  // trajectory id -> collector
  std::set<std::string> acked_;
  uint64_t recorded_ = 0;
  Subscription steps_, acks_;
};

std::vector<std::string> student_args(const std::string& expert, const std::string& out, const std::string& dagger) {
  return {"learner", "--builtin", "middle_c", "--expert-job",       expert, "--out",           out, "--set",
          kSmallBc,  "--set",     dagger,     "--checkpoint-every", "1",    "--publish-every", "10"};
}

// Every stored expert action equals the expert's mean action on the rebuilt observation, bit for bit.
void expect_exact_relabelling(const std::vector<dataset::Shard>& shards, const std::string& expert_ckpt) {
  auto bytes = read_file(expert_ckpt);
  ASSERT_TRUE(bytes.ok());
  auto archive = decode_archive(*bytes, expert_ckpt);
  ASSERT_TRUE(archive.ok());
  auto expert = policy::load_checkpoint_policy(*archive, expert_ckpt);
  ASSERT_TRUE(expert.ok()) << expert.status().message();
  size_t checked = 0;
  for (const auto& shard : shards) {
    EXPECT_EQ(shard.info.expert_sha256, sha256_hex(*bytes)) << shard.path;
    auto goals = dataset::clip_goals(shard.info);
    ASSERT_TRUE(goals.ok()) << goals.status().message();
    const int obs_dim = kGoalDim + static_cast<int>(shard.info.state_dim), ad = static_cast<int>(shard.info.action_dim);
    std::vector<float> obs(static_cast<size_t>(obs_dim)), label(static_cast<size_t>(ad));
    for (const auto& t : shard.trajectories)
      for (int s = 0; s < t.steps; ++s) {
        dataset::observation(*goals, shard.info, t, s, obs);
        (*expert)->mean_action(obs, label);
        for (int k = 0; k < ad; ++k)
          ASSERT_EQ(label[static_cast<size_t>(k)], t.expert_actions[static_cast<size_t>(s * ad + k)])
              << t.id << " step " << s << " action " << k;
        ++checked;
      }
  }
  EXPECT_GT(checked, 100u);
}

TEST(Dagger, CollectsRelabelsRecordsAndSucceeds) {
  const std::string expert = "expert-" + test_name() + "-" + std::to_string(getpid());
  const std::string experts = make_expert(expert);
  const std::string data = temp_dir("data"), out = temp_dir("student");
  ChildProcess store = spawn({"ckpt", "serve", experts});
  ChildProcess recorder = spawn({"dataset", "record", data, "--flush-s", "0.5"}, true);
  // Target 0: the first student episode ends the job (the target's arithmetic is the tracker
  // test's); the job must still wait until the recorder has every trajectory.
  ChildProcess student = spawn(
      student_args(expert, out, "dagger.min_expert_f1=0,dagger.target_return_fraction=0,dagger.target_f1_fraction=0"),
      true);
  ChildProcess collector = spawn({"collector", "--job", expert + ".dagger", "--job-wait", "30"});
  const std::string report = student.read_stdout();
  ASSERT_EQ(student.wait(120s).value_or(-1), 0) << report;
  EXPECT_NE(report.find("\"outcome\":\"succeeded\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"unrecorded\":0,"), std::string::npos) << report;
  collector.signal(SIGINT);
  EXPECT_EQ(collector.wait(30s).value_or(-1), 0);
  recorder.signal(SIGINT);
  const std::string recorded = recorder.read_stdout();
  EXPECT_EQ(recorder.wait(30s).value_or(-1), 0) << recorded;

  auto files = dataset::list_shards(data);
  ASSERT_TRUE(files.ok());
  ASSERT_FALSE(files->empty());
  uint64_t duplicates = 0;
  auto shards = dataset::load_shards(*files, &duplicates);
  ASSERT_TRUE(shards.ok()) << shards.status().message();
  EXPECT_EQ(duplicates, 0u);
  size_t expert_runs = 0, student_runs = 0;
  for (const auto& s : *shards) {
    EXPECT_EQ(s.info.job_id, expert + ".dagger");
    EXPECT_EQ(s.info.expert_job_id, expert);
    // Every setting it was collected with: the student's, the collection's and the env's.
    std::set<std::string> keys;
    for (const auto& [k, v] : s.info.config) keys.insert(k);
    for (const char* k : {"bc.hidden", "bc.updates_per_step", "dagger.target_f1_fraction", "task.reward", "scene.hand"})
      EXPECT_TRUE(keys.contains(k)) << k << " missing from " << s.path;
    for (const auto& t : s.trajectories) (t.expert_acted ? expert_runs : student_runs)++;
  }
  EXPECT_GE(expert_runs, 5u);  // the warm-up: dagger.warmup_trajectories whole expert episodes
  EXPECT_GE(student_runs, 1u);
  expect_exact_relabelling(*shards, newest_checkpoint(experts, expert));
  store.signal(SIGINT);
}

TEST(Dagger, KillNineOfCollectorStudentLearnerAndRecorderLosesNothingAndRecordsNothingTwice) {
  const std::string expert = "expert-" + test_name() + "-" + std::to_string(getpid());
  const std::string experts = make_expert(expert), job = expert + ".dagger";
  const std::string data = temp_dir("data"), out = temp_dir("student");
  Watch watch(job);
  ChildProcess store = spawn({"ckpt", "serve", experts});
  const std::vector<std::string> record = {"dataset", "record", data, "--flush-s", "0.3"};
  ChildProcess recorder = spawn(record, true);
  // An unreachable target: the job runs until its trajectory budget.
  const auto args = student_args(
      expert, out,
      "dagger.min_expert_f1=0,dagger.target_return_fraction=10,dagger.max_trajectories=40,dagger.resend_s=1");
  ChildProcess student = spawn(args, true);
  ChildProcess collector = spawn({"collector", "--job", job, "--collector-id", "c1", "--job-wait", "30"});
  ASSERT_TRUE(wait_until([&] { return watch.recorded() >= 4; }, 90s));
  collector.signal(SIGKILL);
  ASSERT_TRUE(collector.wait(10s).has_value());
  ChildProcess collector2 = spawn({"collector", "--job", job, "--collector-id", "c2", "--job-wait", "30"});
  const uint64_t before_recorder_kill = watch.recorded() + 4;
  ASSERT_TRUE(wait_until([&] { return watch.recorded() >= before_recorder_kill; }, 90s));
  recorder.signal(SIGKILL);
  ASSERT_TRUE(recorder.wait(10s).has_value());
  const size_t finished_then = watch.finished();
  ASSERT_TRUE(wait_until([&] { return watch.finished() >= finished_then + 3; }, 90s));  // made while it was down
  ChildProcess recorder2 = spawn(record, true);
  const uint64_t before_learner_kill = watch.recorded() + 4;
  ASSERT_TRUE(wait_until([&] { return watch.recorded() >= before_learner_kill; }, 90s));
  student.signal(SIGKILL);
  ASSERT_TRUE(student.wait(10s).has_value());
  ChildProcess student2 = spawn(args, true);  // resumes from its checkpoint and replay file
  const std::string report = student2.read_stdout();
  ASSERT_EQ(student2.wait(180s).value_or(-1), 3) << report;  // below target: the budget was spent
  EXPECT_NE(report.find("\"resumed\":true"), std::string::npos) << report;
  EXPECT_NE(report.find("\"outcome\":\"below_target\""), std::string::npos) << report;
  // Every trajectory the live collector finished reaches the disk (resent while the recorder was
  // down); only the killed collector's unacknowledged ones may be lost.
  EXPECT_TRUE(wait_until([&] { return watch.unacked({"c1"}).empty(); }, 60s))
      << watch.unacked({"c1"}).size() << " trajectories never acknowledged";
  collector2.signal(SIGINT);
  EXPECT_EQ(collector2.wait(30s).value_or(-1), 0);
  recorder2.signal(SIGINT);
  const std::string recorded = recorder2.read_stdout();
  EXPECT_EQ(recorder2.wait(30s).value_or(-1), 0) << recorded;
  EXPECT_EQ(recorded.find("\"existing\":0,"), std::string::npos) << recorded;  // it found the first one's shards

  auto files = dataset::list_shards(data);
  ASSERT_TRUE(files.ok());
  std::set<std::string> ids;
  for (const std::string& f : *files) {
    auto shard = dataset::read_shard(f);  // every shard opens and verifies
    ASSERT_TRUE(shard.ok()) << shard.status().message();
    for (const auto& t : shard->trajectories) EXPECT_TRUE(ids.insert(t.id).second) << t.id << " recorded twice";
  }
  for (const std::string& id : watch.acked()) EXPECT_TRUE(ids.contains(id)) << id << " acknowledged but not on disk";
  store.signal(SIGINT);
}

TEST(Dagger, ACollectorsRefusalOfTheExpertFailsTheJobWithItsReason) {
  const std::string expert = "expert-" + test_name() + "-" + std::to_string(getpid());
  const std::string experts = make_expert(expert);  // a few hundred steps: it plays nothing (F1 ~0)
  const std::string out = temp_dir("student"), log = temp_dir("log") + "/student.log";
  ChildProcess store = spawn({"ckpt", "serve", experts});
  // The default floor, dagger.min_expert_f1 = 0.75.
  ChildProcess student =
      spawn({"learner", "--builtin", "middle_c", "--expert-job", expert, "--out", out, "--set", kSmallBc}, false, log);
  ChildProcess collector = spawn({"collector", "--job", expert + ".dagger", "--job-wait", "30"});
  const int code = student.wait(90s).value_or(-1);
  const std::string text = testing::read_text(log);
  EXPECT_EQ(code, 2) << text;  // the expert it was given is bad input (invalid_argument: exit status 2)
  EXPECT_NE(text.find("fails: collector"), std::string::npos) << text;
  EXPECT_NE(text.find("below dagger.min_expert_f1 0.75: it is not used as an expert"), std::string::npos) << text;
  EXPECT_NE(collector.wait(30s).value_or(-1), 0);  // it refused and said so
  store.signal(SIGINT);
}

// The collector pulls its expert from the bus and refuses what is not one. The dagger job is
// announced by the test (its student's learner would do it).
class ExpertRefusal : public ::testing::Test {
 protected:
  void announce(const std::string& expert, const std::string& extra_config = "") {
    bus_ = testing::open_bus(Vendor::kCyclone, "announcer");
    auto song = music::find_builtin_song("middle_c");
    ASSERT_TRUE(song.has_value());
    JobSpec spec;
    spec.job_id = job_ = expert + ".dagger";
    spec.kind = JobKind::kDagger;
    spec.song_spec = *song;
    auto traj = music::make_trajectory(*song);
    ASSERT_TRUE(traj.ok());
    spec.clip_spec = music::split_clips(*traj, song->song_id).at(0);
    spec.seed = 1;
    spec.config = "dagger.expert_job = " + expert + "\ndagger.expert_wait_s = 5\n" + extra_config;
    spec.state_dim = kStateDim;
    spec.action_dim = kActionDim;
    pub_ = std::move(bus_->publisher<JobSpec>(topics::kJobs).value());
    ASSERT_TRUE(pub_.write(spec).ok());
  }
  // Runs a collector on the job; returns its exit code and puts its log in `log`.
  int collect(std::string& log) {
    const std::string path = temp_dir("log") + "/collector.log";
    ChildProcess c = spawn({"collector", "--job", job_, "--job-wait", "30"}, false, path);
    const int code = c.wait(90s).value_or(-1);
    log = testing::read_text(path);
    return code;
  }
  std::unique_ptr<Bus> bus_;
  Publisher<JobSpec> pub_;
  std::string job_;
};

TEST_F(ExpertRefusal, AnExpertBelowTheFloorIsNotUsed) {
  const std::string expert = "expert-" + test_name() + "-" + std::to_string(getpid());
  const std::string experts = make_expert(expert);  // a few hundred steps: it plays nothing (F1 ~0)
  ChildProcess store = spawn({"ckpt", "serve", experts});
  announce(expert);  // the default floor, dagger.min_expert_f1 = 0.75
  std::string log;
  EXPECT_NE(collect(log), 0) << log;
  EXPECT_NE(log.find("below dagger.min_expert_f1 0.75: it is not used as an expert"), std::string::npos) << log;
  store.signal(SIGINT);
}

TEST_F(ExpertRefusal, ACorruptExpertCheckpointFailsTheJobWithItsReason) {
  const std::string expert = "expert-" + test_name() + "-" + std::to_string(getpid());
  announce(expert, "dagger.min_expert_f1 = 0\n");
  auto bus = testing::open_bus(Vendor::kCyclone, "fake-learner");
  auto pub = CheckpointPublisher::create(*bus, "fake-learner");
  ASSERT_TRUE(pub.ok());
  // Bytes that are not an archive (they arrive intact: the chunks' hashes are of these bytes).
  const std::vector<uint8_t> garbage(4096, 0x5a);
  ASSERT_TRUE((*pub)->publish(expert, 1, 0, 0, garbage).ok());
  std::string log;
  EXPECT_NE(collect(log), 0) << log;
  EXPECT_NE(log.find("the expert checkpoint of '" + expert + "' v1"), std::string::npos) << log;
  // An archive that is not a learner's: no policy.
  Archive empty;
  empty.metadata["job_id"] = expert;
  ASSERT_TRUE((*pub)->publish(expert, 2, 0, 0, encode_archive(empty)).ok());
  EXPECT_NE(collect(log), 0) << log;
  EXPECT_NE(log.find("not a pianola learner checkpoint"), std::string::npos) << log;
}

}  // namespace
}  // namespace pianola
