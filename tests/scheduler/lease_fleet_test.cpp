// The scheduler with real learners and actors that take their work by lease, as real processes over
// loopback DDS, with real signals:
//   - kill -9 of the scheduler while a job runs: the learner keeps training through the outage
//     (longer than a lease), reattaches after the restart, and the job is never granted twice;
//   - kill -9 of a learner: its lease expires, a second learner (with an empty checkpoint
//     directory) gets the job, pulls the checkpoint over DDS and resumes it rather than restarting;
//   - `pianola up` runs the pipeline to the end, and a second `up` finds the queue finished;
//   - `pianola agent` restarts an actor killed with SIGKILL and stops all its children on SIGTERM.
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <signal.h>

#include <gtest/gtest.h>

#include "common/dds/topics.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "tests/common/fleet_helpers.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using testing::read_text;
using testing::temp_dir;
const char* kSmall = testing::kSmallDroq;

ChildProcess spawn(std::vector<std::string> args, bool capture = false, const std::string& log = "") {
  return testing::spawn_pianola(std::move(args), capture, log);
}

ChildProcess spawn_scheduler(const std::string& db, const std::string& log, const std::string& lease_s = "4") {
  return spawn({"scheduler", "--db", db, "--lease", lease_s}, false, log);
}

ChildProcess spawn_learner(const std::string& out, const std::string& log) {
  return spawn(
      {"learner", "--scheduler", "--out", out, "--set", kSmall, "--checkpoint-every", "1", "--publish-every", "10"},
      true, log);
}

// The scheduler's status body, or "" when it does not answer.
std::string status_body(Bus& bus) {
  auto r = scheduler::control_request(bus, ControlRequest{scheduler::random_request_id("t"), "test", "status", ""}, 5);
  return r.ok() && r->ok ? r->body_json : "";
}

// The JSON object of one job in a status body ("" if absent).
std::string job_json(const std::string& body, const std::string& job) {
  const size_t p = body.find("{\"job_id\":\"" + job + "\"");
  if (p == std::string::npos) return "";
  size_t e = body.find("{\"job_id\":", p + 1);
  if (e == std::string::npos) e = body.find("],\"fleet\"", p);
  return body.substr(p, e - p);
}

// A job's field: the text after "key": up to the next ',' (numbers, quoted strings without commas).
std::string job_field(const std::string& job, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  const size_t p = job.find(k);
  if (p == std::string::npos) return "";
  std::string v = job.substr(p + k.size(), job.find(',', p) - p - k.size());
  if (!v.empty() && v.front() == '"') v = v.substr(1, v.size() - 2);
  return v;
}

uint64_t job_u64(const std::string& job, const std::string& key) {
  const std::string v = job_field(job, key);
  return v.empty() ? 0 : std::stoull(v);
}

// The newest LearnerTelemetry per job id.
class LearnerWatch {
 public:
  explicit LearnerWatch(Bus& bus) {
    auto s = bus.subscribe<LearnerTelemetry>(topics::kLearnerTelemetry, [this](const LearnerTelemetry& t) {
      std::lock_guard lock(mu_);
      last_[t.job_id] = t;
    });
    EXPECT_TRUE(s.ok());
    sub_ = std::move(s).value();
  }
  std::optional<LearnerTelemetry> get(const std::string& job) {
    std::lock_guard lock(mu_);
    auto it = last_.find(job);
    if (it == last_.end()) return std::nullopt;
    return it->second;
  }

 private:
  std::mutex mu_;
  std::map<std::string, LearnerTelemetry> last_;
  Subscription sub_;
};

int submit(const std::vector<std::string>& extra) {
  std::vector<std::string> a = {"submit", "--builtin", "middle_c", "--timeout", "30"};
  a.insert(a.end(), extra.begin(), extra.end());
  ChildProcess c = spawn(a, true);
  (void)c.read_stdout();
  return c.wait(60s).value_or(-1);
}

void stop(ChildProcess& c) {
  c.signal(SIGTERM);
  if (!c.wait(30s)) c.signal(SIGKILL);
}

TEST(LeaseFleet, SchedulerKilledWhileAJobRunsLosesNothingAndGrantsNothingTwice) {
  const std::string dir = temp_dir("run");
  const std::string db = dir + "/sched.db", logs = dir + "/";
  auto bus = testing::open_bus(Vendor::kCyclone, "lease-test");
  ASSERT_NE(bus, nullptr);
  LearnerWatch watch(*bus);
  // A lease of 8 s: after the restart the learner's heartbeats must get through rediscovery on a
  // loaded 2-core machine within one lease.
  ChildProcess sched = spawn_scheduler(db, logs + "sched1.log", "8");
  ChildProcess learner = spawn_learner(dir + "/ckpt", logs + "learner.log");
  ChildProcess actor = spawn({"actor", "--scheduler", "--actor-id", "a1"}, false, logs + "actor.log");
  // A budget that the learner cannot spend before the scheduler is back, and can within the 120 s
  // wait below. The ratio is held (default 0.1 updates per env step), so env steps come at ten times
  // the small learner's update rate (190-1000 updates/s here) or at the actor's 700-800 steps/s,
  // whichever is less; the outage is 10 s. A job that finishes while the scheduler is down loses its
  // result message: its lease then expires and the job is granted again and succeeds at once from
  // its final checkpoint (nothing lost, but a second lease).
  ASSERT_EQ(submit({"--steps", "30000"}), 0);
  const std::string job = "q000001-0";

  // The job runs and its progress reaches the scheduler through heartbeats.
  ASSERT_TRUE(wait_until([&] { return job_u64(job_json(status_body(*bus), job), "env_steps") > 300; }, 90000ms))
      << status_body(*bus) << read_text(logs + "learner.log");
  const std::string before = job_json(status_body(*bus), job);
  EXPECT_EQ(job_field(before, "state"), "leased") << before;
  EXPECT_EQ(job_u64(before, "actors"), 1u) << before;
  // The monitor sees the same fleet, by subscribing only.
  {
    ChildProcess monitor = spawn({"monitor", "--once", "--json", "--wait", "3"}, true);
    const std::string snap = monitor.read_stdout();
    EXPECT_EQ(monitor.wait(30s).value_or(-1), 0);
    EXPECT_NE(snap.find("{\"job_id\":\"" + job + "\",\"learner\":{"), std::string::npos) << snap;
    EXPECT_NE(snap.find("\"actor_id\":\"a1\""), std::string::npos) << snap;
    EXPECT_NE(snap.find("\"scheduler\":{\"scheduler_id\":"), std::string::npos) << snap;
  }

  // kill -9, and stay down longer than a lease (8 s): the learner keeps training meanwhile.
  sched.signal(SIGKILL);
  ASSERT_TRUE(sched.wait(10s).has_value());
  const uint64_t steps_at_kill = watch.get(job).value_or(LearnerTelemetry{}).env_steps;
  std::this_thread::sleep_for(10s);
  const uint64_t steps_after_outage = watch.get(job).value_or(LearnerTelemetry{}).env_steps;
  EXPECT_GT(steps_after_outage, steps_at_kill + 100) << "the learner stalled while the scheduler was down";

  // Restart on the same database: the lease is still the learner's; the job finishes under it.
  ChildProcess sched2 = spawn_scheduler(db, logs + "sched2.log", "8");
  std::string done;
  ASSERT_TRUE(wait_until(
      [&] {
        done = job_json(status_body(*bus), job);
        return job_field(done, "state") == "succeeded";
      },
      120000ms))
      << done << read_text(logs + "sched2.log");
  EXPECT_EQ(job_u64(done, "leases"), 1u) << "granted twice: " << done;
  EXPECT_EQ(job_u64(done, "expirations"), 0u) << done;
  EXPECT_GE(job_u64(done, "env_steps"), 30000u) << done;
  if (job_u64(done, "leases") != 1) ADD_FAILURE() << read_text(logs + "sched2.log") << read_text(logs + "learner.log");
  EXPECT_GT(job_u64(done, "checkpoint_version"), 0u) << done;
  const std::string log2 = read_text(logs + "sched2.log");
  EXPECT_NE(log2.find("held from before the restart"), std::string::npos) << log2;

  stop(actor);
  stop(learner);
  const std::string report = learner.read_stdout();
  EXPECT_NE(report.find("\"job\":\"" + job + "\""), std::string::npos) << report;
  stop(sched2);
  fs::remove_all(dir);
}

TEST(LeaseFleet, KilledLearnersJobIsReleasedAndResumedFromItsCheckpointElsewhere) {
  const std::string dir = temp_dir("run");
  const std::string db = dir + "/sched.db", logs = dir + "/";
  const std::string ckpt1 = dir + "/ckpt-node1", ckpt2 = dir + "/ckpt-node2";
  auto bus = testing::open_bus(Vendor::kCyclone, "lease-test");
  ASSERT_NE(bus, nullptr);
  ChildProcess sched = spawn_scheduler(db, logs + "sched.log");
  ChildProcess learner1 = spawn_learner(ckpt1, logs + "learner1.log");
  ChildProcess actor = spawn({"actor", "--scheduler", "--actor-id", "a1"}, false, logs + "actor.log");
  // node 1's checkpoint store, which outlives its learner
  ChildProcess serve = spawn({"ckpt", "serve", ckpt1}, false, logs + "serve.log");
  ASSERT_EQ(submit({"--steps", "4000"}), 0);
  const std::string job = "q000001-0";

  std::string running;
  ASSERT_TRUE(wait_until(
      [&] {
        running = job_json(status_body(*bus), job);
        return job_u64(running, "checkpoint_version") >= 3;
      },
      90000ms))
      << running << read_text(logs + "learner1.log");
  const uint64_t steps_at_kill = job_u64(running, "env_steps");
  learner1.signal(SIGKILL);
  ASSERT_TRUE(learner1.wait(10s).has_value());

  // A learner on "another node" (its own, empty checkpoint directory) takes the job after expiry.
  ChildProcess learner2 = spawn_learner(ckpt2, logs + "learner2.log");
  std::string done;
  ASSERT_TRUE(wait_until(
      [&] {
        done = job_json(status_body(*bus), job);
        return job_field(done, "state") == "succeeded";
      },
      150000ms))
      << done << read_text(logs + "learner2.log") << read_text(logs + "sched.log");
  EXPECT_EQ(job_u64(done, "leases"), 2u) << done;
  EXPECT_EQ(job_u64(done, "expirations"), 1u) << done;
  EXPECT_NE(job_field(done, "errors").find("expired"), std::string::npos) << done;
  EXPECT_EQ(job_u64(done, "attempts"), 0u) << "an expiry is not a failure: " << done;
  stop(learner2);
  const std::string report = learner2.read_stdout();
  EXPECT_NE(report.find("\"resumed\":true"), std::string::npos) << report;
  const std::string log2 = read_text(logs + "learner2.log");
  EXPECT_NE(log2.find("pulled checkpoint"), std::string::npos) << log2;
  EXPECT_GT(steps_at_kill, 0u);
  stop(actor);
  stop(serve);
  stop(sched);
  fs::remove_all(dir);
}

TEST(LeaseFleet, UpRunsTheBuiltInSetToTheEndAndASecondRunResumesIt) {
  const std::string dir = temp_dir("up");
  // A target no 1500-step run reaches: both jobs finish below it (not succeeded), and up says so.
  ChildProcess up = spawn({"up", "--out", dir, "--songs", "middle_c,c_major_scale_right", "--steps", "1500",
                           "--target-f1", "0.999", "--set", kSmall, "--actors", "1", "--lease", "5"},
                          true, dir + "-up.log");
  const std::string out = up.read_stdout();
  ASSERT_EQ(up.wait(300s).value_or(-1), 0) << out << read_text(dir + "-up.log");
  EXPECT_NE(out.find("below_target"), std::string::npos) << out;
  EXPECT_EQ(out.find(" succeeded "), std::string::npos) << "no job may succeed below its target: " << out;
  EXPECT_NE(read_text(dir + "-up.log").find("0 succeeded, 2 below target"), std::string::npos)
      << read_text(dir + "-up.log");
  const std::string log = read_text(dir + "-up.log");
  EXPECT_NE(log.find("every job finished"), std::string::npos) << log;
  // Both jobs trained to their budget and left checkpoints.
  for (const char* j : {"q000001-0", "q000001-1"}) EXPECT_TRUE(fs::exists(fs::path(dir) / "checkpoints" / j)) << j;
  // Again: the same submission is found in the database, nothing new is trained.
  ChildProcess again = spawn({"up", "--out", dir, "--songs", "middle_c,c_major_scale_right", "--steps", "1500",
                              "--target-f1", "0.999", "--set", kSmall, "--actors", "1", "--lease", "5"},
                             true, dir + "-up2.log");
  (void)again.read_stdout();
  ASSERT_EQ(again.wait(120s).value_or(-1), 0) << read_text(dir + "-up2.log");
  const std::string log2 = read_text(dir + "-up2.log");
  EXPECT_NE(log2.find("found from an earlier run"), std::string::npos) << log2;
  EXPECT_NE(log2.find("every job finished"), std::string::npos) << log2;
  fs::remove_all(dir);
  fs::remove(dir + "-up.log");
  fs::remove(dir + "-up2.log");
}

// Pids of the processes whose command line contains `needle` (as one argument).
std::vector<pid_t> pids_with_arg(const std::string& needle) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const std::string cmd = read_text(e.path().string() + "/cmdline");
    size_t p = 0;
    for (size_t q; (q = cmd.find('\0', p)) != std::string::npos; p = q + 1)
      if (cmd.compare(p, q - p, needle) == 0) out.push_back(static_cast<pid_t>(std::stol(name)));
  }
  return out;
}

TEST(LeaseFleet, AgentRestartsAKilledActorAndStopsThemAllOnSigterm) {
  const std::string dir = temp_dir("agent");
  const std::string name = "agent-test-" + std::to_string(getpid());
  ChildProcess agent = spawn({"agent", "--actors", "2", "--name", name, "--log-dir", dir}, false, dir + "/agent.log");
  const std::string a0 = name + "/actor-0", a1 = name + "/actor-1";
  ASSERT_TRUE(wait_until([&] { return pids_with_arg(a0).size() == 1 && pids_with_arg(a1).size() == 1; }, 20000ms))
      << read_text(dir + "/agent.log");
  const pid_t victim = pids_with_arg(a0).front();
  const pid_t other = pids_with_arg(a1).front();
  ASSERT_EQ(::kill(victim, SIGKILL), 0);
  ASSERT_TRUE(wait_until(
      [&] {
        auto now = pids_with_arg(a0);
        return now.size() == 1 && now.front() != victim;
      },
      20000ms))
      << "the killed actor was not restarted: " << read_text(dir + "/agent.log");
  EXPECT_EQ(pids_with_arg(a1), std::vector<pid_t>{other}) << "the other actor was disturbed";
  agent.signal(SIGTERM);
  EXPECT_EQ(agent.wait(60s).value_or(-1), 0);
  EXPECT_TRUE(pids_with_arg(a0).empty() && pids_with_arg(a1).empty()) << "children left behind";
  const std::string log = read_text(dir + "/agent.log");
  EXPECT_NE(log.find("actor-0 exited with 137"), std::string::npos) << log;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace pianola
