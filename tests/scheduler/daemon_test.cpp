// The scheduler daemon and `pianola submit` / `status` as real processes over loopback DDS: a
// submission survives kill -9 of the scheduler right after it was answered, repeats are idempotent,
// unparsable songs are rejected by name, leases are granted over DDS, SIGTERM stops it cleanly.
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <signal.h>
#include <thread>

#include <gtest/gtest.h>

#include "common/dds/topics.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path p =
      fs::temp_directory_path() / ("pianola-sched-" + std::string(info->name()) + "-" + std::to_string(getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

ChildProcess spawn(std::vector<std::string> args, bool capture) {
  std::vector<std::string> argv = {PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  for (const char* a : {"--dds", "cyclone", "--domain"}) argv.emplace_back(a);
  argv.push_back(std::to_string(PIANOLA_TEST_DOMAIN));
  auto c = ChildProcess::spawn(argv, {{}, capture, {}});
  EXPECT_TRUE(c.ok()) << c.status().message();
  return std::move(c).value();
}

struct Outcome {
  int code = -1;
  std::string out;
};

Outcome run(std::vector<std::string> args) {
  ChildProcess c = spawn(std::move(args), true);
  Outcome r;
  r.out = c.read_stdout();
  r.code = c.wait(30s).value_or(-1);
  return r;
}

// The string value of the first "key":"..." in a JSON text, or "".
std::string field(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\":";
  size_t p = json.find(k);
  if (p == std::string::npos) return "";
  p = json.find('"', p + k.size());
  if (p == std::string::npos) return "";
  const size_t e = json.find('"', p + 1);
  return json.substr(p + 1, e - p - 1);
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

TEST(SchedulerDaemon, SubmissionsSurviveKillMinus9AndLeasesAreGrantedOverDds) {
  const std::string dir = temp_dir(), db = dir + "/db";
  const std::string rid = "daemon-test-" + std::to_string(getpid());
  ChildProcess sched = spawn({"scheduler", "--db", db}, false);

  Outcome sub = run({"submit", "--builtin", "twinkle", "--builtin", "middle_c", "--json", "--request-id", rid});
  ASSERT_EQ(sub.code, 0) << sub.out;
  const std::string queue = field(sub.out, "queue_id");
  ASSERT_FALSE(queue.empty()) << sub.out;
  EXPECT_NE(sub.out.find("\"jobs_created\":2"), std::string::npos) << sub.out;
  // The reply came after the commit: a kill -9 right now loses nothing.
  sched.signal(SIGKILL);
  EXPECT_EQ(sched.wait(10s).value_or(-1), 128 + SIGKILL);

  sched = spawn({"scheduler", "--db", db}, false);
  Outcome st = run({"status", queue, "--json"});
  ASSERT_EQ(st.code, 0) << st.out;
  EXPECT_EQ(field(st.out, "queue_id"), queue) << st.out;
  EXPECT_EQ(count(st.out, "\"state\":\"queued\""), 2u) << st.out;
  EXPECT_NE(st.out.find("\"queued\":2"), std::string::npos) << st.out;
  Outcome human = run({"status"});
  EXPECT_EQ(human.code, 0);
  EXPECT_NE(human.out.find(queue), std::string::npos) << human.out;

  // The same request id again: the same queue, nothing new.
  Outcome again = run({"submit", "--builtin", "twinkle", "--builtin", "middle_c", "--json", "--request-id", rid});
  ASSERT_EQ(again.code, 0) << again.out;
  EXPECT_EQ(field(again.out, "queue_id"), queue);
  EXPECT_NE(again.out.find("\"jobs_created\":0"), std::string::npos) << again.out;
  Outcome st2 = run({"status", queue, "--json"});
  EXPECT_EQ(count(st2.out, "\"job_id\""), 2u) << st2.out;

  // A missing file is rejected by name; the rest is accepted.
  const std::string missing = dir + "/no_such_song.mid";
  Outcome part = run({"submit", missing, "--builtin", "chord_progression", "--json"});
  ASSERT_EQ(part.code, 0) << part.out;
  EXPECT_NE(part.out.find(missing), std::string::npos) << part.out;
  EXPECT_NE(part.out.find("\"songs_accepted\":1"), std::string::npos) << part.out;
  EXPECT_NE(field(part.out, "queue_id"), queue);
  // Nothing parsable at all: exit 1, nothing sent.
  EXPECT_EQ(run({"submit", missing, "--timeout", "3"}).code, 1);
  // Unknown verbs and queues are answered with an error, and the daemon carries on.
  EXPECT_EQ(run({"status", "no-such-queue"}).code, 1);
  EXPECT_EQ(run({"cancel", "no-such-job"}).code, 1);

  // A worker's LeaseRequest gets a LeaseGrant with the song and clip.
  auto bus = testing::open_bus(Vendor::kCyclone, "daemon-test");
  ASSERT_NE(bus, nullptr);
  const std::string worker = "test-worker-" + std::to_string(getpid());
  std::mutex mu;
  std::condition_variable cv;
  std::optional<LeaseGrant> grant;
  SubscribeOptions<LeaseGrant> so;
  so.want = [&](const LeaseGrant& g) { return g.worker_id == worker; };
  auto grants = bus->subscribe<LeaseGrant>(
      topics::kLeaseGrants,
      [&](const LeaseGrant& g) {
        std::lock_guard lock(mu);
        grant = g;
        cv.notify_all();
      },
      so);
  ASSERT_TRUE(grants.ok()) << grants.status().message();
  auto requests = bus->publisher<LeaseRequest>(topics::kLeaseRequests);
  ASSERT_TRUE(requests.ok());
  ASSERT_TRUE(requests->wait_for_readers(1, 15s));
  ASSERT_TRUE(grants->wait_for_writers(1, 15s));
  LeaseRequest req;
  req.request_id = "lease-" + worker;
  req.worker_id = worker;
  req.role = WorkerRole::kLearner;
  req.kinds = {JobKind::kSpecialist};
  req.slots = 1;
  req.host = "localhost";
  ASSERT_TRUE(requests->write(req).ok());
  {
    std::unique_lock lock(mu);
    ASSERT_TRUE(cv.wait_for(lock, 15s, [&] { return grant.has_value(); })) << "no lease grant";
  }
  EXPECT_EQ(grant->request_id, req.request_id);
  EXPECT_FALSE(grant->lease_id.empty());
  EXPECT_EQ(grant->kind, JobKind::kSpecialist);
  EXPECT_FALSE(grant->song_spec.notes.empty());
  EXPECT_EQ(grant->clip_spec.song_id, grant->song_spec.song_id);
  EXPECT_GT(grant->clip_spec.num_steps, 0u);
  EXPECT_EQ(grant->lease_timeout_s, 30.0);
  EXPECT_NE(grant->seed, 0u);
  EXPECT_NE(grant->config.find("job.step_budget = "), std::string::npos) << grant->config;
  Outcome leased = run({"status", "--json"});
  EXPECT_NE(leased.out.find("\"worker\":\"" + worker + "\""), std::string::npos) << leased.out;

  // The worker's heartbeat keeps the lease; a failed result puts the job back with its reason.
  auto beats = bus->publisher<Heartbeat>(topics::kHeartbeats);
  auto results = bus->publisher<JobResult>(topics::kJobResults);
  ASSERT_TRUE(beats.ok());
  ASSERT_TRUE(results.ok());
  ASSERT_TRUE(results->wait_for_readers(1, 15s));
  Heartbeat hb;
  hb.worker_id = worker;
  hb.role = WorkerRole::kLearner;
  hb.leases = {LeaseProgress{grant->lease_id, grant->job_id, 1234, 0.25f, 0}};
  hb.host = "localhost";
  ASSERT_TRUE(beats->write(hb).ok());
  JobResult failed;
  failed.lease_id = grant->lease_id;
  failed.job_id = grant->job_id;
  failed.worker_id = worker;
  failed.outcome = JobOutcome::kFailed;
  failed.reason = "test: the learner ran out of memory";
  ASSERT_TRUE(results->write(failed).ok());
  const std::string job_json = "\"job_id\":\"" + grant->job_id + "\"";
  auto job_status = [&] {
    const std::string all = run({"status", "--json"}).out;
    const size_t p = all.find(job_json);
    return p == std::string::npos ? std::string() : all.substr(p, all.find('}', p) - p);
  };
  ASSERT_TRUE(wait_until([&] { return job_status().find("\"attempts\":1") != std::string::npos; }, 20000ms))
      << job_status();
  const std::string back = job_status();
  EXPECT_NE(back.find("\"state\":\"queued\""), std::string::npos) << back;
  EXPECT_NE(back.find("out of memory"), std::string::npos) << back;
  // Operators: cancel, then retry, the same job.
  EXPECT_EQ(run({"cancel", grant->job_id}).code, 0);
  EXPECT_NE(job_status().find("\"state\":\"cancelled\""), std::string::npos) << job_status();
  EXPECT_EQ(run({"retry", grant->job_id}).code, 0);
  EXPECT_NE(job_status().find("\"state\":\"queued\""), std::string::npos) << job_status();

  sched.signal(SIGTERM);
  EXPECT_EQ(sched.wait(15s).value_or(-1), 0);
  fs::remove_all(dir);
}

// The lease protocol with the workers' own client (scheduler::LeaseClient), no MuJoCo: actors are
// spread over the running jobs, follow them when one ends, and a cancelled job's learner is told
// to stop by a revocation.
// A lease client of `role` for specialist jobs, named `id` plus this test's pid, asking every 0.3 s.
std::unique_ptr<scheduler::LeaseClient> lease_client(Bus& bus, const std::string& id, WorkerRole role) {
  scheduler::LeaseClientOptions o;
  o.worker_id = id + "-" + std::to_string(getpid());
  o.role = role;
  o.kinds = {JobKind::kSpecialist};
  o.host = "test";
  o.request_every_s = 0.3;
  auto c = scheduler::LeaseClient::create(bus, o);
  EXPECT_TRUE(c.ok()) << c.status().message();
  return std::move(c).value();
}

TEST(SchedulerDaemon, ActorsAreSpreadOverRunningJobsAndMovedWhenOneEndsAndCancelRevokes) {
  const std::string dir = temp_dir(), db = dir + "/db";
  ChildProcess sched = spawn({"scheduler", "--db", db, "--lease", "6", "--expire-every", "0.2"}, false);
  ASSERT_EQ(run({"submit", "--builtin", "twinkle", "--builtin", "middle_c", "--steps", "1000"}).code, 0);
  auto bus = testing::open_bus(Vendor::kCyclone, "daemon-test-workers");
  ASSERT_NE(bus, nullptr);
  auto client = [&](const std::string& id, WorkerRole role) { return lease_client(*bus, id, role); };
  auto timeout = [start = std::chrono::steady_clock::now()] { return std::chrono::steady_clock::now() - start > 30s; };
  auto l1 = client("learner-1", WorkerRole::kLearner);
  auto l2 = client("learner-2", WorkerRole::kLearner);
  auto g1 = l1->acquire(timeout);
  auto g2 = l2->acquire(timeout);
  ASSERT_TRUE(g1 && g2) << "no learner grants";
  ASSERT_NE(g1->job_id, g2->job_id);
  EXPECT_NE(g1->config.find("job.step_budget = 1000"), std::string::npos) << g1->config;

  std::vector<std::unique_ptr<scheduler::LeaseClient>> actors;
  std::map<std::string, int> per_job;
  std::map<std::string, std::string> actor_job;
  for (int i = 0; i < 3; ++i) {
    actors.push_back(client("actor-" + std::to_string(i), WorkerRole::kActor));
    auto g = actors.back()->acquire(timeout);
    ASSERT_TRUE(g) << "actor " << i << " got no job";
    EXPECT_EQ(g->role, WorkerRole::kActor);
    ++per_job[g->job_id];
    actor_job[actors.back()->options().worker_id] = g->job_id;
  }
  // Three actors over two running jobs: 2 + 1 (the scheduler never stacks them on one job).
  ASSERT_EQ(per_job.size(), 2u);
  EXPECT_EQ(std::max(per_job[g1->job_id], per_job[g2->job_id]), 2);

  // Learner 1's job ends: its actors are moved to the job still running, by a new grant.
  ASSERT_TRUE(l1->finish(JobOutcome::kSucceeded, "", 0.9f, 1000, 3).ok());
  for (auto& a : actors) {
    if (actor_job[a->options().worker_id] != g1->job_id) continue;
    ASSERT_TRUE(wait_until([&] { return a->lost(); }, 15000ms)) << "actor on the finished job was not moved";
    auto moved = a->acquire(timeout);
    ASSERT_TRUE(moved);
    EXPECT_EQ(moved->job_id, g2->job_id);
  }
  const std::string status = run({"status", "--json"}).out;
  EXPECT_NE(status.find("\"job_id\":\"" + g1->job_id + "\""), std::string::npos);
  EXPECT_NE(status.find("\"state\":\"succeeded\""), std::string::npos) << status;
  EXPECT_NE(status.find("\"actors\":3"), std::string::npos) << "all three actors on the running job: " << status;
  EXPECT_NE(status.find(l2->options().worker_id), std::string::npos) << "fleet members listed: " << status;

  // Cancelling the running job revokes learner 2's lease at its next heartbeat.
  EXPECT_EQ(run({"cancel", g2->job_id}).code, 0);
  EXPECT_TRUE(wait_until([&] { return l2->lost(); }, 15000ms)) << "no revocation after cancel";

  sched.signal(SIGTERM);
  EXPECT_EQ(sched.wait(15s).value_or(-1), 0);
  fs::remove_all(dir);
}

// Collection after training with the workers' own lease client: a queue submitted with --collect
// has a dagger job per specialist; a collector is assigned to a running dagger job and never to a
// specialist, an actor never to a dagger job; the dagger job's grant names its expert; a specialist
// below the queue's floor skips its dagger job, with the reason in status and telemetry.
std::unique_ptr<scheduler::LeaseClient> client_for(Bus& bus, const std::string& id, WorkerRole role,
                                                   std::vector<JobKind> kinds) {
  scheduler::LeaseClientOptions o;
  o.worker_id = id + "-" + std::to_string(getpid());
  o.role = role;
  o.kinds = std::move(kinds);
  o.host = "test";
  o.request_every_s = 0.3;
  auto c = scheduler::LeaseClient::create(bus, o);
  EXPECT_TRUE(c.ok()) << c.status().message();
  return std::move(c).value();
}

TEST(SchedulerDaemon, CollectorsFeedDaggerJobsAndActorsSpecialistsOnly) {
  const std::string dir = temp_dir(), db = dir + "/db";
  ChildProcess sched = spawn({"scheduler", "--db", db, "--lease", "6", "--expire-every", "0.2"}, false);
  Outcome sub = run({"submit", "--builtin", "twinkle", "--builtin", "middle_c", "--steps", "1000", "--collect", "--set",
                     "dagger.min_expert_f1=0.5,dagger.max_trajectories=9", "--json"});
  ASSERT_EQ(sub.code, 0) << sub.out;
  EXPECT_NE(sub.out.find("\"jobs_created\":4"), std::string::npos) << sub.out;
  const std::string q = field(sub.out, "queue_id");
  auto bus = testing::open_bus(Vendor::kCyclone, "daemon-test-collect");
  ASSERT_NE(bus, nullptr);
  std::mutex mu;
  std::optional<SchedulerTelemetry> telemetry;
  auto tsub = bus->subscribe<SchedulerTelemetry>(topics::kSchedulerTelemetry, [&](const SchedulerTelemetry& t) {
    std::lock_guard lock(mu);
    telemetry = t;
  });
  ASSERT_TRUE(tsub.ok());
  auto within = [](std::chrono::seconds s) {
    return [s, start = std::chrono::steady_clock::now()] { return std::chrono::steady_clock::now() - start > s; };
  };
  auto specialist_learner = client_for(*bus, "learner-s", WorkerRole::kLearner, {JobKind::kSpecialist});
  auto student_learner = client_for(*bus, "learner-d", WorkerRole::kLearner, {JobKind::kDagger});
  auto collector = client_for(*bus, "collector", WorkerRole::kCollector, {JobKind::kDagger});
  auto actor = client_for(*bus, "actor", WorkerRole::kActor, {JobKind::kSpecialist});

  auto spec = specialist_learner->acquire(within(30s));
  ASSERT_TRUE(spec) << "no specialist grant";
  EXPECT_EQ(spec->kind, JobKind::kSpecialist);
  EXPECT_EQ(spec->config.find("dagger."), std::string::npos) << spec->config;
  // Only a specialist runs: no dagger job to grant, nothing for the collector.
  EXPECT_FALSE(student_learner->acquire(within(2s))) << "a dagger job granted before its specialist succeeded";
  EXPECT_FALSE(collector->acquire(within(2s))) << "a collector was put on a specialist job";
  auto fed = actor->acquire(within(15s));
  ASSERT_TRUE(fed);
  EXPECT_EQ(fed->job_id, spec->job_id);

  // The specialist succeeds above the queue's floor: its dagger job is granted, naming the expert.
  specialist_learner->report(1000, 0.8f, 2);
  ASSERT_TRUE(specialist_learner->finish(JobOutcome::kSucceeded, "", 0.8f, 1000, 2).ok());
  auto dagger = student_learner->acquire(within(30s));
  ASSERT_TRUE(dagger) << "no dagger grant after the specialist succeeded";
  EXPECT_EQ(dagger->kind, JobKind::kDagger);
  EXPECT_EQ(dagger->clip_spec, spec->clip_spec);
  EXPECT_NE(dagger->config.find("dagger.expert_job = " + spec->job_id + "\n"), std::string::npos) << dagger->config;
  EXPECT_NE(dagger->config.find("learner.algorithm = bc\n"), std::string::npos) << dagger->config;
  EXPECT_NE(dagger->config.find("dagger.max_trajectories = 9\n"), std::string::npos) << dagger->config;
  auto collecting = collector->acquire(within(15s));
  ASSERT_TRUE(collecting) << "the collector got no dagger job";
  EXPECT_EQ(collecting->job_id, dagger->job_id);
  EXPECT_EQ(collecting->role, WorkerRole::kCollector);
  EXPECT_EQ(collecting->kind, JobKind::kDagger);
  // The actor's job ended; the one job running is a dagger job, which it never feeds.
  ASSERT_TRUE(wait_until([&] { return actor->lost(); }, 15000ms)) << "the actor was not moved off the ended job";
  EXPECT_FALSE(actor->acquire(within(3s))) << "an actor was put on a dagger job";

  // The other specialist runs (its actor with it) and ends below the floor: its dagger job is skipped.
  auto spec2 = specialist_learner->acquire(within(30s));
  ASSERT_TRUE(spec2);
  auto fed2 = actor->acquire(within(15s));
  ASSERT_TRUE(fed2);
  EXPECT_EQ(fed2->job_id, spec2->job_id);
  specialist_learner->report(1000, 0.2f, 1);
  ASSERT_TRUE(specialist_learner->finish(JobOutcome::kSucceeded, "", 0.2f, 1000, 1).ok());
  const std::string reason = "expert " + spec2->job_id + " F1 0.200 below dagger.min_expert_f1 0.5";
  std::string status;
  ASSERT_TRUE(wait_until(
      [&] {
        status = run({"status", "--json"}).out;
        return status.find("\"skipped\":1") != std::string::npos;
      },
      15000ms))
      << status;
  EXPECT_NE(status.find("\"state\":\"skipped\""), std::string::npos) << status;
  EXPECT_NE(status.find(reason), std::string::npos) << status;
  EXPECT_NE(status.find("\"collect\":true"), std::string::npos) << status;
  const std::string text = run({"status", q}).out;
  EXPECT_NE(text.find("SKIPPED"), std::string::npos) << text;
  EXPECT_NE(text.find(reason), std::string::npos) << text;
  const size_t row = status.find("{\"job_id\":\"" + dagger->job_id + "\"");
  ASSERT_NE(row, std::string::npos) << status;
  EXPECT_NE(status.substr(row, status.find('}', row) - row).find("\"collectors\":1"), std::string::npos) << status;
  ASSERT_TRUE(wait_until(
      [&] {
        std::lock_guard lock(mu);
        return telemetry && telemetry->skipped == 1 && telemetry->collectors == 1;
      },
      10000ms))
      << "telemetry counts skipped jobs and collectors";

  // The dagger job ends: no other dagger job runs, so the collector's lease is revoked.
  ASSERT_TRUE(student_learner->finish(JobOutcome::kSucceeded, "", 0.7f, 500, 1).ok());
  EXPECT_TRUE(wait_until([&] { return collector->lost(); }, 15000ms)) << "the collector was not told to stop";

  sched.signal(SIGTERM);
  EXPECT_EQ(sched.wait(15s).value_or(-1), 0);
  fs::remove_all(dir);
}

// Placement by the learners' InsertCredit: of two running jobs, one whose learner holds its two
// actors back while busy (saturated) gives one of them to the one whose learner waits for data
// (starving), and the count-evening rebalance does not move it back.
TEST(SchedulerDaemon, ActorsMoveFromASaturatedJobToOneThatNeedsData) {
  const std::string dir = temp_dir(), db = dir + "/db";
  ChildProcess sched = spawn({"scheduler", "--db", db, "--lease", "6", "--expire-every", "0.2"}, false);
  ASSERT_EQ(run({"submit", "--builtin", "twinkle", "--builtin", "middle_c", "--steps", "1000"}).code, 0);
  auto bus = testing::open_bus(Vendor::kCyclone, "daemon-test-credit");
  ASSERT_NE(bus, nullptr);
  auto client = [&](const std::string& id, WorkerRole role) { return lease_client(*bus, id, role); };
  auto timeout = [start = std::chrono::steady_clock::now()] { return std::chrono::steady_clock::now() - start > 60s; };
  auto l1 = client("learner-1", WorkerRole::kLearner);
  auto l2 = client("learner-2", WorkerRole::kLearner);
  auto g1 = l1->acquire(timeout);
  auto g2 = l2->acquire(timeout);
  ASSERT_TRUE(g1 && g2) << "no learner grants";
  std::vector<std::unique_ptr<scheduler::LeaseClient>> actors;
  std::map<std::string, std::string> actor_job;
  for (int i = 0; i < 3; ++i) {
    actors.push_back(client("actor-" + std::to_string(i), WorkerRole::kActor));
    auto g = actors.back()->acquire(timeout);
    ASSERT_TRUE(g) << "actor " << i << " got no job";
    actor_job[actors.back()->options().worker_id] = g->job_id;
  }
  std::map<std::string, int> per_job;
  for (const auto& [w, j] : actor_job) ++per_job[j];
  const std::string full = per_job[g1->job_id] == 2 ? g1->job_id : g2->job_id;
  const std::string hungry = full == g1->job_id ? g2->job_id : g1->job_id;
  ASSERT_EQ(per_job[full], 2);

  // The learners' credits, as a learner publishes them (pianola/credit), five a second.
  auto pub = bus->publisher<InsertCredit>(topics::kCredit);
  ASSERT_TRUE(pub.ok()) << pub.status().message();
  std::atomic<bool> stop{false};
  std::thread credits([&] {
    while (!stop) {
      for (const auto& [job, idle] : {std::pair{full, 0.0f}, std::pair{hungry, 0.8f}}) {
        InsertCredit c;
        c.job_id = job;
        c.learner_id = "test";
        c.held = true;
        c.learner_idle = idle;
        c.updates_per_insert = 1;
        c.achieved_updates_per_insert = 0.97f;
        c.actors = static_cast<uint32_t>(per_job[job]);
        c.unix_s = unix_now();
        (void)pub->write(c);
      }
      std::this_thread::sleep_for(200ms);  // a publishing period, not a wait for a condition
    }
  });
  scheduler::LeaseClient* moved = nullptr;
  ASSERT_TRUE(wait_until(
      [&] {
        for (auto& a : actors)
          if (a->lost()) moved = a.get();
        return moved != nullptr;
      },
      20000ms))
      << "no actor left the saturated job";
  EXPECT_EQ(actor_job[moved->options().worker_id], full) << "the actor that moved came from the saturated job";
  auto again = moved->acquire(timeout);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->job_id, hungry);
  const std::string status = run({"status", "--json"}).out;
  EXPECT_NE(status.find("\"updates_per_env_step\":0.9700,\"target_updates_per_env_step\":1.0000"), std::string::npos)
      << "status shows a running job's ratio from its learner's credit: " << status;
  // 1 + 2 now: the count rule would even out 2 + 1 only towards a job that is not saturated.
  EXPECT_FALSE(wait_until(
      [&] {
        for (auto& a : actors)
          if (a->lost()) return true;
        return false;
      },
      7000ms))
      << "an actor was moved back onto the saturated job";
  stop = true;
  credits.join();
  sched.signal(SIGTERM);
  EXPECT_EQ(sched.wait(15s).value_or(-1), 0);
  fs::remove_all(dir);
}

// The scale check at small size (the full-size figures come from the same command as a benchmark):
// 200 virtual learners in 2 processes lease, heartbeat and finish all 2,089 jobs of a queue against
// the real daemon over DDS; every job must be granted exactly once and finish, none lost.
TEST(SchedulerDaemon, ASimulatedFleetOf200FinishesEveryJobOnceAndLosesNone) {
  Outcome r = run({"bench", "scheduler", "--workers", "200", "--rounds", "1", "--work-ms", "20", "--json"});
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("\"lost\":0,\"duplicated\":0,\"lease_mismatch\":0"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"grants\":2089"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace pianola
