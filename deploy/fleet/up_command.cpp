// `pianola up`: the whole pipeline on one machine — the scheduler, a checkpoint store, learners and
// actors as supervised child processes on this machine's DDS domain (loopback by default), a built-in
// song set submitted to the scheduler, and live progress until every job has finished.
//
// Everything durable lives under --out: the scheduler's database, the checkpoints and the children's
// logs. The submission's request id is derived from what is submitted, so running `up` again with
// the same songs and budget finds its queue in the database and carries on (jobs resume from their
// checkpoints) instead of submitting it twice.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <signal.h>
#include <sstream>
#include <unistd.h>

#include "common/checkpoint/archive.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/bus_options.h"
#include "common/dds/topics.h"
#include "common/hash.h"
#include "common/music/builtin.h"
#include "common/process.h"
#include "common/scheduling/client.h"
#include "common/shutdown.h"
#include "deploy/fleet/commands.h"
#include "deploy/fleet/config_checks.h"
#include "deploy/fleet/supervisor.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola up [--out DIR] [--songs NAME,...] [--steps S] [--target-f1 X] [--learners N]\n"
    "                  [--actors N] [--collect [--collectors N]] [--set k=v,...] [--config FILE] [--lease S]\n"
    "                  [DDS flags]\n"
    "\n"
    "Runs the pipeline on this machine: `pianola scheduler` (database DIR/scheduler.db), a checkpoint\n"
    "store (`pianola ckpt serve DIR/checkpoints`), N learners and M actors taking their work from the\n"
    "scheduler, all supervised (a child that dies is restarted). Submits the built-in songs as one\n"
    "queue and prints progress every 2 s until every job has finished. Ctrl-C stops everything cleanly\n"
    "(learners checkpoint and give their jobs back); running it again with the same DIR resumes.\n"
    "Children's logs go to DIR/logs/.\n"
    "\n"
    "With --collect the queue asks for DAgger collection after training (pianola submit --collect):\n"
    "N collectors (`pianola collector --scheduler`, default 1) and a recorder (`pianola dataset record\n"
    "DIR/dataset`) join, each clip's dagger job runs once its specialist succeeded at or above\n"
    "dagger.min_expert_f1, and the dagger.* keys of --set/--config are the queue's.\n";

int fail(const Status& st) { return command_failure("up", st); }

struct Live {
  std::mutex mu;
  std::map<std::string, LearnerTelemetry> learners;  // by job
  std::map<std::string, ActorTelemetry> actors;      // by actor
};

int run(int argc, char** argv) {
  const std::vector<FlagSpec> flags = {
      {"out", true, "directory for the database, checkpoints and logs (default ./pianola-up)"},
      {"songs", true, "built-in songs, comma-separated (default: all of them)"},
      {"steps", true, "env-step budget per job (default 250000)"},
      {"target-f1", true, "a job succeeds once an evaluation reaches this F1 (default 0.8; 0: on its budget)"},
      {"learners", true, "learner processes (default 1)"},
      {"actors", true, "actor processes (default: cores - learners, at least 1)"},
      {"collect", false, "DAgger collection after training: a dagger job per clip, collectors and a recorder"},
      {"collectors", true, "with --collect: collector processes (default 1)"},
      {"set", true, "learner/task settings, k=v,... (droq.*, scene.*, task.*)"},
      {"config", true, "a file of such settings, one k = v per line"},
      {"lease", true, "lease timeout in seconds (default 30)"},
      {"checkpoint-every", true, "seconds between checkpoints (default 30)"},
      {"help", false, "show this help"},
  };
  auto parsed = parse_command("up", argc, argv, 2, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  const long long cores = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  // A job either plays (an evaluation at F1 0.8) or ends below its target after 250k env steps
  // (about 60k updates at the default ratio: some 35 minutes of one CPU core).
  auto steps = args->get_int("steps", 250000, 1, 1LL << 50);
  auto target = args->get_double("target-f1", 0.8);
  auto nlearners = args->get_int("learners", 1, 1, 256);
  auto lease = args->get_double("lease", 30);
  auto ckpt_every = args->get_double("checkpoint-every", 30);
  for (const Status& st : {steps.status(), target.status(), nlearners.status(), lease.status(), ckpt_every.status()})
    if (!st.ok()) return fail(st);
  auto nactors = args->get_int("actors", std::max(1LL, cores - *nlearners), 1, 4096);
  if (!nactors.ok()) return fail(nactors.status());
  const bool collect = args->has("collect");
  if (args->has("collectors") && !collect) return fail(invalid_argument("--collectors goes with --collect"));
  auto ncollectors = args->get_int("collectors", 1, 1, 4096);
  if (!ncollectors.ok()) return fail(ncollectors.status());
  const long long collecting = collect ? *ncollectors + 1 : 0;  // the collectors and the recorder
  if (!(*target >= 0 && *target <= 1)) return fail(invalid_argument("--target-f1 must be in [0, 1]"));
  // Every child is a DDS participant on this host, and so are `up` itself and a monitor or two.
  const int participants = static_cast<int>(*nlearners + *nactors + collecting) + 2 + 4;
  if (participants > BusOptions{}.max_participants_per_host)
    return fail(invalid_argument("--learners + --actors (+ --collectors): " + std::to_string(participants) +
                                 " DDS participants on one host and domain; at most " +
                                 std::to_string(BusOptions{}.max_participants_per_host) +
                                 " fit (run more on other hosts, see deploy/CLUSTER.md)"));
  if (!(*lease >= 2)) return fail(invalid_argument("--lease must be at least 2 s"));
  auto config = config_from_args(*args, job_config_checks());
  if (!config.ok()) return fail(config.status());
  std::map<std::string, std::string> dagger_keys;  // the queue's config with --collect
  for (const auto& [k, v] : *config)
    if (k.rfind("dagger.", 0) == 0 && k != "dagger.expert_job") dagger_keys[k] = v;

  // The song set.
  std::vector<Song> songs;
  if (auto list = args->get("songs")) {
    std::stringstream ss(*list);
    for (std::string name; std::getline(ss, name, ',');) {
      auto s = music::find_builtin_song(name);
      if (!s) {
        std::string known;
        for (const auto& b : music::builtin_songs()) known += (known.empty() ? "" : ", ") + b.title;
        return fail(invalid_argument("--songs: no built-in song '" + name + "' (there are: " + known + ")"));
      }
      songs.push_back(*s);
    }
  } else {
    songs = music::builtin_songs();
  }
  if (songs.empty()) return fail(invalid_argument("--songs is empty"));

  const fs::path out = args->get_or("out", "pianola-up");
  std::error_code ec;
  fs::create_directories(out / "logs", ec);
  if (ec) return fail(unavailable("cannot create " + (out / "logs").string() + ": " + ec.message()));
  const std::string ckpt_dir = (out / "checkpoints").string();

  const BusOptions bo = args->bus_options();
  const std::vector<std::string> dds = bus_flags(bo);
  const std::string exe = self_executable();
  Supervisor fleet("pianola up");
  auto add = [&](const std::string& name, std::vector<std::string> a, int tier) {
    a.insert(a.begin(), exe);
    a.insert(a.end(), dds.begin(), dds.end());
    fleet.add(name, std::move(a), (out / "logs" / (name + ".log")).string(), tier);
  };
  char lease_s[32];
  std::snprintf(lease_s, sizeof lease_s, "%g", *lease);
  // Tier 0, the services, stop last; tier 1, the workers, first (a learner gives its job back to the
  // scheduler as it stops).
  add("scheduler", {"scheduler", "--db", (out / "scheduler.db").string(), "--lease", lease_s}, 0);
  add("ckpt-serve", {"ckpt", "serve", ckpt_dir}, 0);
  for (long long i = 0; i < *nlearners; ++i) {
    std::vector<std::string> a = {"learner", "--scheduler",        "--out",
                                  ckpt_dir,  "--checkpoint-every", std::to_string(*ckpt_every)};
    for (const char* pass : {"set", "config"})
      if (auto v = args->get(pass)) a.insert(a.end(), {std::string("--") + pass, *v});
    add("learner-" + std::to_string(i), a, 1);
  }
  const std::string host = host_name();
  for (long long i = 0; i < *nactors; ++i)
    add("actor-" + std::to_string(i), {"actor", "--scheduler", "--actor-id", "actor-" + std::to_string(i) + "@" + host},
        1);
  if (collect) {
    // The recorder is a service (tier 0): it outlives the collectors, which resend what it missed.
    add("recorder", {"dataset", "record", (out / "dataset").string()}, 0);
    for (long long i = 0; i < *ncollectors; ++i)
      add("collector-" + std::to_string(i),
          {"collector", "--scheduler", "--collector-id", "collector-" + std::to_string(i) + "@" + host}, 1);
  }

  ShutdownSignal shutdown;
  BusOptions mine = bo;
  mine.participant_name = "pianola-up";
  auto bus = Bus::open(mine);
  if (!bus.ok()) return fail(bus.status());
  Live live;
  auto lsub = (*bus)->subscribe<LearnerTelemetry>(topics::kLearnerTelemetry, [&](const LearnerTelemetry& t) {
    std::lock_guard lock(live.mu);
    live.learners[t.job_id] = t;
  });
  auto asub = (*bus)->subscribe<ActorTelemetry>(topics::kActorTelemetry, [&](const ActorTelemetry& t) {
    std::lock_guard lock(live.mu);
    live.actors[t.actor_id] = t;
  });
  for (const Status& st : {lsub.status(), asub.status()})
    if (!st.ok()) return fail(st);

  // Start order: the scheduler and the store first, so that workers find them.
  if (Status st = fleet.start_all(); !st.ok()) return fail(st);
  std::fprintf(
      stderr, "pianola up: scheduler, checkpoint store, %lld learner(s), %lld actor(s)%s on domain %u; logs in %s\n",
      *nlearners, *nactors, collect ? (", " + std::to_string(*ncollectors) + " collector(s), a recorder").c_str() : "",
      bo.domain, (out / "logs").string().c_str());

  // The submission: its request id is a hash of what is submitted, so a rerun is the same queue.
  QueueSubmission sub;
  sub.client = process_id("up");
  sub.kind = JobKind::kSpecialist;
  sub.target_f1 = static_cast<float>(*target);
  sub.step_budget = static_cast<uint64_t>(*steps);
  sub.songs = songs;
  sub.collect = collect;
  if (collect && !dagger_keys.empty()) sub.config = format_key_values(dagger_keys);
  Fnv1a64 h;
  for (const auto& s : songs) h.add(s.song_id);
  h.add(std::to_string(sub.step_budget));
  h.add(std::to_string(sub.target_f1));
  if (collect) h.add("collect\n" + sub.config);  // (without --collect: the same id as before it existed)
  char rid[40];
  std::snprintf(rid, sizeof rid, "up-%016llx", static_cast<unsigned long long>(h.value()));
  sub.request_id = rid;
  auto reply = scheduler::submit_queue(**bus, sub, 60);
  if (!reply.ok() || !reply->error.empty()) {
    fleet.stop_all();
    return fail(reply.ok() ? unavailable("the scheduler refused the submission: " + reply->error) : reply.status());
  }
  const std::string queue = reply->queue_id;
  std::fprintf(stderr, "pianola up: queue %s (%zu songs%s); Ctrl-C stops, running it again resumes\n", queue.c_str(),
               songs.size(), reply->jobs_created == 0 ? ", found from an earlier run" : "");

  // Supervise and report until the queue is done or Ctrl-C.
  const auto t0 = Clock::now();
  auto last_print = Clock::now() - std::chrono::seconds(10);
  std::string last_body;
  bool finished = false;
  int failed_jobs = 0;
  while (!shutdown.wait_for(std::chrono::milliseconds(250))) {
    fleet.poll();
    if (Clock::now() - last_print < std::chrono::seconds(2)) continue;
    last_print = Clock::now();
    auto status = scheduler::control_request(
        **bus, ControlRequest{scheduler::random_request_id("up-status"), sub.client, "status", queue}, 5);
    if (!status.ok() || !status->ok) {
      std::fprintf(stderr, "pianola up: no status from the scheduler (%s)\n",
                   status.ok() ? status->error.c_str() : status.status().message().c_str());
      continue;
    }
    last_body = status->body_json;
    const uint64_t queued = scheduler::status_number(last_body, "queued").value_or(0);
    const uint64_t leased = scheduler::status_number(last_body, "leased").value_or(0);
    const uint64_t succeeded = scheduler::status_number(last_body, "succeeded").value_or(0);
    const uint64_t failed = scheduler::status_number(last_body, "failed").value_or(0);
    const uint64_t cancelled = scheduler::status_number(last_body, "cancelled").value_or(0);
    const uint64_t below = scheduler::status_number(last_body, "below_target").value_or(0);
    const uint64_t skipped = scheduler::status_number(last_body, "skipped").value_or(0);
    const uint64_t total = queued + leased + succeeded + below + failed + cancelled + skipped;
    std::string running;
    double actor_rate = 0;
    size_t actors_seen = 0;
    {
      std::lock_guard lock(live.mu);
      const double now = unix_now();
      for (const auto& [job, t] : live.learners) {
        if (now - t.unix_s > 5) continue;
        char buf[200];
        std::snprintf(buf, sizeof buf, " | %s: %llu env steps, %.0f upd/s, %.2f/%.2f upd/step, eval F1 %.3f",
                      job.c_str(), static_cast<unsigned long long>(t.env_steps), t.updates_per_s, t.updates_per_insert,
                      t.target_updates_per_insert, t.eval_f1);
        running += buf;
      }
      for (const auto& [id, t] : live.actors)
        if (now - t.unix_s < 5) actor_rate += t.steps_per_s, ++actors_seen;
    }
    std::fprintf(
        stderr,
        "[%4.0fs] jobs %llu/%llu done (%llu succeeded, %llu below target, %llu failed, %llu skipped; %llu running, "
        "%llu queued), %zu actors %.0f steps/s%s\n",
        std::chrono::duration<double>(Clock::now() - t0).count(),
        static_cast<unsigned long long>(succeeded + below + failed + cancelled + skipped),
        static_cast<unsigned long long>(total), static_cast<unsigned long long>(succeeded),
        static_cast<unsigned long long>(below), static_cast<unsigned long long>(failed),
        static_cast<unsigned long long>(skipped), static_cast<unsigned long long>(leased),
        static_cast<unsigned long long>(queued), actors_seen, actor_rate, running.c_str());
    if (total > 0 && queued + leased == 0) {
      finished = true;
      failed_jobs = static_cast<int>(failed);
      break;
    }
  }
  if (!finished) std::fprintf(stderr, "pianola up: stopping (learners checkpoint and give their jobs back)\n");
  fleet.stop_all();
  if (!last_body.empty()) std::printf("%s", scheduler::status_text(last_body).c_str());
  std::fprintf(stderr, "pianola up: %s; %d child restart(s); state kept in %s\n",
               finished ? "every job finished" : "stopped", fleet.restarts(), out.string().c_str());
  return finished && failed_jobs > 0 ? 1 : 0;
}

}  // namespace

Command up_command() { return {"up", "run the whole pipeline on this machine (scheduler, learners, actors)", &run}; }

}  // namespace pianola
