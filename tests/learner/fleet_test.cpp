// A learner and actors as real processes over loopback DDS, with real signals: actors killed with
// SIGKILL, the learner killed with SIGKILL and restarted on its checkpoint directory, transitions
// that must be refused, and `pianola train` + `pianola eval` end to end.
#include <atomic>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <signal.h>
#include <thread>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/dds/topics.h"
#include "common/process.h"
#include "tests/common/fleet_helpers.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using testing::dds_flags;
using testing::temp_dir;
const char* kSmall = testing::kSmallDroq;

std::string job_name() {
  return std::string("fleet-") + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "-" +
         std::to_string(getpid());
}

ChildProcess spawn(std::vector<std::string> args, bool capture = false) {
  return testing::spawn_pianola(std::move(args), capture);
}

ChildProcess spawn_learner(const std::string& job, const std::string& out, std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"learner", "--builtin",       "middle_c", "--job", job,    "--out",
                                out,       "--steps",         "1000000",  "--set", kSmall, "--checkpoint-every",
                                "1",       "--publish-every", "10"};
  a.insert(a.end(), extra.begin(), extra.end());
  return spawn(a, true);
}

ChildProcess spawn_actor(const std::string& job, const std::string& id) {
  return spawn({"actor", "--job", job, "--actor-id", id, "--job-wait", "30"});
}

// Watches a job's learner and actor telemetry and weights.
class Watch {
 public:
  explicit Watch(const std::string& job) : job_(job), bus_(testing::open_bus(Vendor::kCyclone, "watch")) {
    SubscribeOptions<LearnerTelemetry> lo;
    lo.want = [this](const LearnerTelemetry& t) { return t.job_id == job_; };
    lsub_ = std::move(bus_->subscribe<LearnerTelemetry>(
                              topics::kLearnerTelemetry,
                              [this](const LearnerTelemetry& t) {
                                std::lock_guard lock(mu_);
                                learner_ = t;
                                ++learner_samples_;
                              },
                              lo)
                          .value());
    SubscribeOptions<ActorTelemetry> ao;
    ao.want = [this](const ActorTelemetry& t) { return t.job_id == job_; };
    asub_ = std::move(bus_->subscribe<ActorTelemetry>(
                              topics::kActorTelemetry,
                              [this](const ActorTelemetry& t) {
                                std::lock_guard lock(mu_);
                                actors_[t.actor_id] = t;
                              },
                              ao)
                          .value());
    SubscribeOptions<PolicyWeights> wo;
    wo.want = [this](const PolicyWeights& w) { return w.job_id == job_; };
    wsub_ = std::move(bus_->subscribe<PolicyWeights>(
                              topics::kWeights,
                              [this](const PolicyWeights& w) {
                                std::lock_guard lock(mu_);
                                weights_version_ = w.version;
                              },
                              wo)
                          .value());
  }
  LearnerTelemetry learner() {
    std::lock_guard lock(mu_);
    return learner_;
  }
  std::optional<ActorTelemetry> actor(const std::string& id) {
    std::lock_guard lock(mu_);
    auto it = actors_.find(id);
    if (it == actors_.end()) return std::nullopt;
    return it->second;
  }
  uint64_t weights_version() {
    std::lock_guard lock(mu_);
    return weights_version_;
  }
  void forget_actor(const std::string& id) {
    std::lock_guard lock(mu_);
    actors_.erase(id);
  }
  bool until(const std::function<bool()>& f, std::chrono::milliseconds timeout) { return wait_until(f, timeout); }
  Bus& bus() { return *bus_; }

 private:
  std::string job_;
  std::unique_ptr<Bus> bus_;
  Subscription lsub_, asub_, wsub_;
  std::mutex mu_;
  LearnerTelemetry learner_;
  uint64_t learner_samples_ = 0;
  std::map<std::string, ActorTelemetry> actors_;
  uint64_t weights_version_ = 0;
};

std::string stop_and_report(ChildProcess& learner) {
  learner.signal(SIGTERM);
  std::string out = learner.read_stdout();
  EXPECT_EQ(learner.wait(30s).value_or(-1), 0) << out;
  return out;
}

TEST(Fleet, LearnerKeepsTrainingWhenAnActorIsKilledAndARestartedActorFollowsTheLatestWeights) {
  const std::string job = job_name(), out = temp_dir("ckpt");
  Watch watch(job);
  ChildProcess learner = spawn_learner(job, out);
  ChildProcess a = spawn_actor(job, job + "/a"), b = spawn_actor(job, job + "/b");
  ASSERT_TRUE(watch.until([&] { return watch.learner().learner_steps > 30; }, 90s)) << "the learner never trained";

  a.signal(SIGKILL);
  EXPECT_EQ(a.wait(10s).value_or(-1), 128 + SIGKILL);
  const uint64_t updates_at_kill = watch.learner().learner_steps;
  EXPECT_TRUE(watch.until([&] { return watch.learner().learner_steps > updates_at_kill + 30; }, 60s))
      << "training stopped after an actor was killed";

  const uint64_t version_at_restart = watch.weights_version();
  ASSERT_GT(version_at_restart, 1u);
  watch.forget_actor(job + "/a");
  ChildProcess a2 = spawn_actor(job, job + "/a");
  EXPECT_TRUE(watch.until(
      [&] {
        auto t = watch.actor(job + "/a");
        return t && t->env_steps > 0 && t->policy_version >= version_at_restart;
      },
      60s))
      << "the restarted actor did not run on the latest weights (v" << version_at_restart << ")";
  const std::string report = stop_and_report(learner);
  EXPECT_NE(report.find("\"resumed\":false"), std::string::npos) << report;
  b.signal(SIGTERM);
  a2.signal(SIGTERM);
  EXPECT_EQ(b.wait(15s).value_or(-1), 0);
  EXPECT_EQ(a2.wait(15s).value_or(-1), 0);
  fs::remove_all(out);
}

TEST(Fleet, KilledLearnerResumesFromItsLastCheckpointAndActorsContinue) {
  const std::string job = job_name(), out = temp_dir("ckpt");
  Watch watch(job);
  ChildProcess learner = spawn_learner(job, out);
  ChildProcess actor = spawn_actor(job, job + "/a");
  // Wait for a checkpoint written after training started. Only the checkpoint files count (what a
  // learner resumes from): a write_file_atomic temporary (".v5.pnl.tmp.XXXXXX") is whole while it is
  // fsynced, before its rename, and a kill in that window leaves no checkpoint behind.
  uint64_t ckpt_updates = 0;
  std::string ckpt_file;
  ASSERT_TRUE(watch.until(
      [&] {
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(fs::path(out) / job, ec)) {
          if (!checkpoint_file_version(e.path().filename().string())) continue;
          auto bytes = read_file(e.path().string());
          if (!bytes.ok()) continue;
          auto a = decode_archive(*bytes, e.path().string());
          if (!a.ok()) continue;
          const uint64_t u = std::stoull(a->get("learner_steps", "ckpt").value());
          if (u > ckpt_updates) ckpt_updates = u, ckpt_file = e.path().string();
        }
        return ckpt_updates > 20;
      },
      120s))
      << "no checkpoint after training started";
  // The replay file is saved after each checkpoint: wait for one (its final name, not a temporary).
  const fs::path replay_file = fs::path(out) / job / "replay.bin";
  ASSERT_TRUE(watch.until([&] { return fs::exists(replay_file); }, 30s)) << "no replay file beside the checkpoints";

  learner.signal(SIGKILL);
  EXPECT_EQ(learner.wait(10s).value_or(-1), 128 + SIGKILL);
  std::this_thread::sleep_for(1500ms);
  EXPECT_FALSE(actor.wait(0ms).has_value()) << "the actor must wait for the learner, not exit";

  const uint64_t actor_steps_before = watch.actor(job + "/a").value_or(ActorTelemetry{}).env_steps;
  ChildProcess learner2 = spawn_learner(job, out);
  // Resumed: its counters start from the checkpoint, not from zero.
  ASSERT_TRUE(watch.until(
      [&] { return watch.learner().learner_id.find(std::to_string(learner2.pid())) != std::string::npos; }, 60s));
  EXPECT_GE(watch.learner().learner_steps, ckpt_updates);
  EXPECT_TRUE(watch.until(
      [&] {
        auto t = watch.actor(job + "/a");
        return t && t->env_steps > actor_steps_before + 50;
      },
      60s))
      << "the actor did not continue with the restarted learner";
  EXPECT_TRUE(watch.until([&] { return watch.learner().learner_steps > ckpt_updates + 20; }, 60s));
  const std::string report = stop_and_report(learner2);
  EXPECT_NE(report.find("\"resumed\":true"), std::string::npos) << report;
  // It restored the replay buffer (at least the 200-transition warm-up it had trained on) instead
  // of starting cold.
  const size_t at = report.find("\"replay_restored\":");
  ASSERT_NE(at, std::string::npos) << report;
  EXPECT_GE(std::stoll(report.substr(at + 18)), 200) << report;
  actor.signal(SIGTERM);
  EXPECT_EQ(actor.wait(15s).value_or(-1), 0);
  fs::remove_all(out);
}

TEST(Fleet, ForeignStaleAndBadTransitionsAreDroppedAndCountedNeverTrainedOn) {
  const std::string job = job_name(), out = temp_dir("ckpt");
  Watch watch(job);
  // Ratio 1: the 100 transitions after the warm-up are 100 updates, 10 weight versions.
  ChildProcess learner = spawn_learner(job, out, {"--max-policy-lag", "1", "--set", "droq.updates_per_step=1"});
  auto pub = watch.bus().publisher<TransitionBatch>(topics::kTransitions);
  ASSERT_TRUE(pub.ok());
  ASSERT_TRUE(pub->wait_for_readers(1, 60s));
  auto batch_of = [](std::vector<Transition> ts) {
    TransitionBatch b;
    b.job_id = ts.front().job_id;
    b.actor_id = ts.front().actor_id;
    b.transitions = std::move(ts);
    return b;
  };
  auto make = [&](uint32_t step, uint64_t version) {
    Transition t;
    t.job_id = job;
    t.actor_id = "test";
    t.step = step % 24;
    t.policy_version = version;
    t.state.assign(kStateDim, 0.1f);
    t.next_state.assign(kStateDim, 0.2f);
    t.action.assign(kActionDim, 0.0f);
    t.reward = 1.0f;
    return t;
  };
  // 300 good transitions: past the 200-step warm-up, so the learner trains and publishes new weights.
  for (uint32_t b = 0; b < 10; ++b) {
    std::vector<Transition> ts;
    for (uint32_t i = 0; i < 30; ++i) ts.push_back(make(b * 30 + i, 1));
    ASSERT_TRUE(pub->write(batch_of(std::move(ts))).ok());
  }
  ASSERT_TRUE(watch.until([&] { return watch.weights_version() >= 4; }, 60s)) << "no training on good data";
  ASSERT_TRUE(watch.until([&] { return watch.learner().replay_size == 300; }, 30s));
  const uint64_t dropped_before = watch.learner().dropped_samples;
  int bad = 0;
  Transition other = make(0, 100), clip = make(0, 100), stale = make(0, 1), nan = make(0, 100), late = make(0, 100);
  other.job_id = job + "-someone-else";
  clip.clip_index = 7;
  nan.state[3] = std::numeric_limits<float>::quiet_NaN();
  late.step = 5000;  // beyond the clip
  // Another job's transitions are not this learner's business: skipped quietly (the topic is shared
  // by every job), never trained on, not counted as dropped. The rest are refused and counted: the
  // learner refuses a wrong clip, a stale policy or a step past the clip per transition, ten to a
  // batch; a NaN fails the bus's validation, which drops its whole batch (here each alone), as it
  // does a batch whose transitions are not all of the batch's job.
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(pub->write(batch_of({other})).ok());
  for (const Transition* t : {&clip, &stale, &late}) {
    ASSERT_TRUE(pub->write(batch_of(std::vector<Transition>(10, *t))).ok());
    bad += 10;
  }
  for (int i = 0; i < 10; ++i, ++bad) ASSERT_TRUE(pub->write(batch_of({nan})).ok());
  TransitionBatch mixed = batch_of({make(1, 100), make(2, 100)});
  mixed.transitions[1].job_id = job + "-someone-else";
  ASSERT_TRUE(pub->write(mixed).ok());
  ++bad;
  EXPECT_TRUE(watch.until([&] { return watch.learner().dropped_samples >= dropped_before + bad; }, 30s))
      << "dropped " << watch.learner().dropped_samples - dropped_before << " of " << bad;
  std::this_thread::sleep_for(1500ms);
  EXPECT_EQ(watch.learner().dropped_samples, dropped_before + bad) << "another job's transitions counted as dropped";
  EXPECT_EQ(watch.learner().replay_size, 300u) << "a refused transition reached the replay buffer";
  stop_and_report(learner);
  fs::remove_all(out);
}

// The update-to-data ratio held from both sides: at 4 updates per env step two actors outrun the
// small learner, so they are held back by its InsertCredit (and say so) and the achieved ratio
// stays within 10 % of 4; with learner.collection=unthrottled nobody holds them and the learner
// falls far below 4.
TEST(Fleet, ActorsAreHeldToTheConfiguredRatioUnlessUnthrottled) {
  for (const bool held : {true, false}) {
    const std::string job = job_name() + (held ? "-held" : "-free"), out = temp_dir("ratio");
    Watch watch(job);
    ChildProcess learner =
        spawn_learner(job, out,
                      {"--set", std::string(kSmall) +
                                    ",droq.updates_per_step=4,learner.collection=" + (held ? "held" : "unthrottled")});
    ChildProcess a0 = spawn_actor(job, job + "/a0"), a1 = spawn_actor(job, job + "/a1");
    // Steady state: well past the warm-up and the slack (64 inserts = 256 updates).
    ASSERT_TRUE(watch.until([&] { return watch.learner().learner_steps >= 3000; }, 120s))
        << "the learner did not reach 3000 updates";
    ASSERT_TRUE(watch.until([&] { return watch.learner().learner_steps >= 4000; }, 120s));
    const LearnerTelemetry t = watch.learner();
    EXPECT_FLOAT_EQ(t.target_updates_per_insert, 4.0f);
    EXPECT_EQ(t.held, held);
    auto actor = watch.actor(job + "/a0");
    ASSERT_TRUE(actor.has_value());
    if (held) {
      EXPECT_NEAR(t.updates_per_insert, 4.0, 0.4) << "achieved ratio";
      EXPECT_GT(actor->credit_wait_fraction, 0.2f) << "an actor ahead of the learner must wait";
    } else {
      EXPECT_LT(t.updates_per_insert, 2.0) << "unthrottled actors outrun a learner at 4 updates per step";
      EXPECT_EQ(actor->credit_wait_fraction, 0.0f);
    }
    const std::string report = stop_and_report(learner);
    EXPECT_NE(report.find(std::string("\"collection\":\"") + (held ? "held" : "unthrottled") + "\""), std::string::npos)
        << report;
    for (ChildProcess* a : {&a0, &a1}) {
      a->signal(SIGTERM);
      EXPECT_TRUE(a->wait(30s).has_value());
    }
    fs::remove_all(out);
  }
}

TEST(Fleet, TrainEndToEndThenEvalTheCheckpoint) {
  const std::string job = job_name(), out = temp_dir("train");
  // Who serves this job's checkpoints while train runs: the learner, and train's checkpoint store.
  auto bus = testing::open_bus(Vendor::kCyclone, "manifest-watch");
  std::mutex mu;
  std::set<std::string> origins;
  SubscribeOptions<CheckpointManifest> mo;
  mo.want = [&](const CheckpointManifest& m) { return m.job_id == job; };
  auto msub = bus->subscribe<CheckpointManifest>(
      topics::kCheckpointManifests,
      [&](const CheckpointManifest& m) {
        std::lock_guard lock(mu);
        origins.insert(m.origin.substr(0, m.origin.find('@')));
      },
      mo);
  ASSERT_TRUE(msub.ok());
  // Non-default log_std bounds: they travel with the weights to the actors and into the checkpoint
  // that eval loads (common/policy/policy.h).
  const std::string config = std::string(kSmall) + ",droq.log_std_min=-5,droq.log_std_max=1";
  ChildProcess train = spawn({"train", "--builtin", "middle_c", "--job", job, "--out", out, "--actors", "2", "--steps",
                              "3000", "--target-f1", "0", "--set", config, "--checkpoint-every", "1"},
                             true);
  const std::string report = train.read_stdout();
  ASSERT_EQ(train.wait(240s).value_or(-1), 0) << report;
  {
    std::lock_guard lock(mu);
    EXPECT_TRUE(origins.count("learner")) << "the learner published no checkpoint";
    EXPECT_TRUE(origins.count("ckpt-serve")) << "train ran no checkpoint store";
  }
  ASSERT_NE(report.find("\"job\":\"" + job + "\""), std::string::npos) << report;
  const auto pos = report.find("\"env_steps\":");
  ASSERT_NE(pos, std::string::npos);
  EXPECT_GE(std::stoull(report.substr(pos + 12)), 3000u) << report;
  const auto cpos = report.find("\"checkpoint\":\"");
  ASSERT_NE(cpos, std::string::npos);
  const std::string ckpt = report.substr(cpos + 14, report.find('"', cpos + 14) - cpos - 14);
  ASSERT_TRUE(fs::exists(ckpt)) << ckpt;
  {
    auto archive = decode_archive(read_file(ckpt).value(), ckpt);
    ASSERT_TRUE(archive.ok()) << archive.status().message();
    const Tensor* bounds = archive->find("policy/actor.log_std_bounds");
    ASSERT_NE(bounds, nullptr) << "the checkpoint's policy has no log_std bounds";
    EXPECT_EQ(bounds->values, (std::vector<float>{-5.0f, 1.0f}));
  }

  auto eval =
      ChildProcess::spawn({PIANOLA_BINARY, "eval", "--ckpt", ckpt, "--builtin", "middle_c", "--json"}, {{}, true, {}});
  ASSERT_TRUE(eval.ok());
  const std::string e = eval->read_stdout();
  ASSERT_EQ(eval->wait(60s).value_or(-1), 0) << e;
  const auto fpos = e.rfind("\"f1\":");
  ASSERT_NE(fpos, std::string::npos) << e;
  const double f1 = std::stod(e.substr(fpos + 5));
  EXPECT_GE(f1, 0.0);
  EXPECT_LE(f1, 1.0);
  // A truncated copy is refused with the file named.
  auto bytes = read_file(ckpt);
  ASSERT_TRUE(bytes.ok());
  const std::string bad = out + "/truncated.pnl";
  ASSERT_TRUE(write_file_atomic(bad, std::span<const uint8_t>(bytes->data(), bytes->size() / 2)).ok());
  auto eval_bad = ChildProcess::spawn({PIANOLA_BINARY, "eval", "--ckpt", bad, "--builtin", "middle_c"}, {{}, true, {}});
  ASSERT_TRUE(eval_bad.ok());
  eval_bad->read_stdout();
  EXPECT_EQ(eval_bad->wait(60s).value_or(-1), 1);
  fs::remove_all(out);
}

}  // namespace
}  // namespace pianola
