// The RP1M++ pipeline under the scheduler, end to end with real processes over loopback DDS: `pianola
// submit --collect` queues a specialist and its dagger job; one leased learner trains the specialist
// (fed by a leased actor) until its budget, which with target 0 is a success; the scheduler then
// releases the dagger job (the queue's floor is 0), the same learner takes it as a bc student with the
// specialist as its expert, a leased collector pulls that expert from `pianola ckpt serve` and
// collects, `pianola dataset record` writes the shards, and the dagger job succeeds once the recorder
// has every trajectory.
#include <filesystem>
#include <signal.h>

#include <gtest/gtest.h>

#include "common/dataset/dataset.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "tests/common/fleet_helpers.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

using namespace std::chrono_literals;
using testing::read_text;
using testing::temp_dir;

ChildProcess spawn(std::vector<std::string> args, bool capture = false, const std::string& log = "") {
  return testing::spawn_pianola(std::move(args), capture, log);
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
  return body.substr(p, body.find("]}", p) - p);
}

void stop(ChildProcess& c) {
  c.signal(SIGINT);
  if (!c.wait(30s)) c.signal(SIGKILL);
}

TEST(Pipeline, TheSchedulerRunsASpecialistThenItsDaggerJobAndTheDatasetHasItsTrajectories) {
  const std::string dir = temp_dir("run");
  const std::string ckpt = dir + "/ckpt", data = dir + "/data", logs = dir + "/";
  auto bus = testing::open_bus(Vendor::kCyclone, "pipeline-test");
  ASSERT_NE(bus, nullptr);
  ChildProcess sched = spawn({"scheduler", "--db", dir + "/sched.db", "--lease", "8"}, false, logs + "sched.log");
  ChildProcess store = spawn({"ckpt", "serve", ckpt}, false, logs + "ckpt.log");
  ChildProcess recorder = spawn({"dataset", "record", data, "--flush-s", "0.5"}, true, logs + "recorder.log");
  // One learner for both jobs, one after the other: the specialist's small DroQ, the student's small
  // BC; the dagger targets 0 (the first student episode reaches them: the tracker test does the
  // arithmetic), so the job ends once the recorder has every trajectory.
  const std::string settings = std::string(testing::kSmallDroq) +
                               ",droq.warmup_steps=50,bc.hidden=32,bc.layers=2,bc.batch_size=16,"
                               "dagger.min_expert_f1=0,dagger.target_return_fraction=0,dagger.target_f1_fraction=0";
  ChildProcess learner = spawn({"learner", "--scheduler", "--out", ckpt, "--jobs", "2", "--set", settings,
                                "--checkpoint-every", "1", "--publish-every", "10"},
                               true, logs + "learner.log");
  ChildProcess actor = spawn({"actor", "--scheduler", "--actor-id", "a1"}, false, logs + "actor.log");
  ChildProcess collector = spawn({"collector", "--scheduler", "--collector-id", "c1"}, false, logs + "collector.log");
  // Target 0: the specialist succeeds on its budget; the queue's floor 0 makes it an expert.
  ChildProcess submit = spawn({"submit", "--builtin", "middle_c", "--steps", "300", "--target-f1", "0", "--collect",
                               "--set", "dagger.min_expert_f1=0", "--timeout", "30"},
                              true);
  const std::string submitted = submit.read_stdout();
  ASSERT_EQ(submit.wait(60s).value_or(-1), 0) << submitted;
  EXPECT_NE(submitted.find("2 jobs created"), std::string::npos) << submitted;
  const std::string specialist = "q000001-0", dagger = "q000001-1";

  const std::string reports = learner.read_stdout();  // until it exits after its two jobs
  ASSERT_EQ(learner.wait(120s).value_or(-1), 0) << reports << read_text(logs + "learner.log");
  EXPECT_NE(reports.find("{\"job\":\"" + specialist + "\",\"outcome\":\"budget_spent\""), std::string::npos) << reports;
  EXPECT_NE(reports.find("{\"job\":\"" + dagger + "\",\"outcome\":\"succeeded\""), std::string::npos) << reports;
  EXPECT_NE(reports.find("\"unrecorded\":0,"), std::string::npos) << reports;

  const std::string body = status_body(*bus);
  const std::string spec_row = job_json(body, specialist), dagger_row = job_json(body, dagger);
  EXPECT_NE(spec_row.find("\"state\":\"succeeded\""), std::string::npos) << body;
  EXPECT_NE(dagger_row.find("\"kind\":\"dagger\""), std::string::npos) << body;
  EXPECT_NE(dagger_row.find("\"state\":\"succeeded\""), std::string::npos) << body;
  EXPECT_NE(dagger_row.find("\"depends_on\":\"" + specialist + "\""), std::string::npos) << body;
  const std::string collector_log = read_text(logs + "collector.log");
  EXPECT_NE(collector_log.find(dagger), std::string::npos) << collector_log;

  stop(collector);
  stop(actor);
  stop(recorder);
  (void)recorder.read_stdout();
  auto files = dataset::list_shards(data);
  ASSERT_TRUE(files.ok()) << files.status().message();
  ASSERT_FALSE(files->empty()) << read_text(logs + "recorder.log");
  uint64_t duplicates = 0;
  auto shards = dataset::load_shards(*files, &duplicates);
  ASSERT_TRUE(shards.ok()) << shards.status().message();
  EXPECT_EQ(duplicates, 0u);
  size_t expert_runs = 0, student_runs = 0;
  for (const auto& s : *shards) {
    EXPECT_EQ(s.info.job_id, dagger);
    EXPECT_EQ(s.info.expert_job_id, specialist);
    for (const auto& t : s.trajectories) (t.expert_acted ? expert_runs : student_runs)++;
  }
  EXPECT_GE(expert_runs, 5u);  // the warm-up: dagger.warmup_trajectories whole expert episodes
  EXPECT_GE(student_runs, 1u);
  stop(store);
  stop(sched);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pianola
