// `pianola submit FILES|DIR [--builtin NAME]...`: sends songs to the scheduler as one queue.
//
// Songs are parsed here (a DIR means every *.mid in it, sorted); those that do not parse are listed
// as rejected and not sent. The rest go in one QueueSubmission, re-sent every 2 s until the
// SubmissionReply with its request id arrives (scheduler::submit_queue; safe: the scheduler is
// idempotent on request ids).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <set>

#include "common/checkpoint/archive.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dagger_config.h"
#include "common/dds/bus.h"
#include "common/json.h"
#include "common/music/builtin.h"
#include "common/music/midi.h"
#include "common/scheduling/client.h"
#include "scheduler/commands/commands.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: pianola submit FILES|DIR [--builtin NAME]... [--kind K] [--priority N] [--target-f1 X] [--steps S]\n"
    "                      [--collect [--set dagger.k=v,...] [--config FILE]] [--request-id ID] [--stretch X]\n"
    "                      [--json] [--timeout S]\n"
    "\n"
    "Sends the songs (MIDI files, every *.mid of a directory, built-in songs) to the scheduler as one\n"
    "queue of specialist jobs, one per 550-step clip, and prints the queue id. Songs that do not\n"
    "parse are listed as rejected and not sent. Exit 0 when the queue was accepted.\n"
    "\n"
    "With --collect every clip also gets a dagger job (DAgger collection, RP1M++) that waits for its\n"
    "specialist: when the specialist succeeds with a best F1 at or above dagger.min_expert_f1 (default\n"
    "0.75) the dagger job is granted to a learner (a bc student) with that specialist as its expert,\n"
    "and collectors (pianola collector --scheduler) collect for it; otherwise it is skipped, and\n"
    "`pianola status` says why. --set/--config give the dagger jobs' dagger.* keys (their floor,\n"
    "targets, trajectory budget; common/dagger_config.h).\n";

const std::vector<FlagSpec> kFlags = {
    {"builtin", true, "a built-in song (repeatable): middle_c, c_major_scale_right, twinkle, ..."},
    {"kind", true, "job kind: specialist (default) or eval (one job per clip); dagger jobs come with --collect"},
    {"collect", false, "a dagger job per clip after its specialist (DAgger collection)"},
    {"set", true, "with --collect: the dagger jobs' settings, dagger.k=v,... (e.g. dagger.min_expert_f1=0.5)"},
    {"config", true, "with --collect: a file of such settings, one dagger.k = v per line"},
    {"priority", true, "queue priority, higher first (default 0)"},
    {"target-f1", true, "a job succeeds once an evaluation reaches this F1 (default 0: budget only)"},
    {"steps", true, "env-step budget per job (default 100000)"},
    {"request-id", true, "idempotency key (default random; printed)"},
    {"stretch", true, "temporal stretch (default 1.25, RP1M)"},
    {"json", false, "print the scheduler's whole reply as JSON"},
    {"timeout", true, "give up after S seconds without a reply (default 30)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("submit", st); }

int run(int argc, char** argv) {
  // Args keeps one value per flag, so the repeatable --builtin is taken out first.
  std::vector<std::string> builtins;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (i >= 2 && std::strcmp(argv[i], "--builtin") == 0 && i + 1 < argc) {
      builtins.emplace_back(argv[++i]);
    } else if (i >= 2 && std::strncmp(argv[i], "--builtin=", 10) == 0) {
      builtins.emplace_back(argv[i] + 10);
    } else {
      rest.push_back(argv[i]);
    }
  }
  rest.push_back(nullptr);
  auto args = Args::parse(static_cast<int>(rest.size()) - 1, rest.data(), 2, kFlags, true);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str());
    return 0;
  }
  auto priority = args->get_int("priority", 0, -1000000, 1000000);
  auto steps = args->get_int("steps", 100000, 1, 1LL << 50);
  auto target = args->get_double("target-f1", 0.0);
  auto stretch = args->get_double("stretch", 1.25);
  auto timeout = args->get_double("timeout", 30.0);
  for (const Status& st : {priority.status(), steps.status(), target.status(), stretch.status(), timeout.status()})
    if (!st.ok()) return fail(st);
  if (!(*target >= 0 && *target <= 1)) return fail(invalid_argument("--target-f1 must be in [0, 1]"));
  if (!(*stretch > 0 && *stretch <= 10)) return fail(invalid_argument("--stretch must be in (0, 10]"));
  if (!(*timeout > 0 && *timeout < 1e6)) return fail(invalid_argument("--timeout must be a number of seconds > 0"));
  if (args->positionals().empty() && builtins.empty())
    return fail(invalid_argument("give MIDI files, a directory or --builtin NAME"));

  QueueSubmission sub;
  sub.request_id = args->get_or("request-id", scheduler::random_request_id("sub"));
  sub.client = process_id("submit");
  const std::string kind = args->get_or("kind", "specialist");
  if (kind == "specialist")
    sub.kind = JobKind::kSpecialist;
  else if (kind == "dagger")
    return fail(invalid_argument(
        "--kind dagger: a dagger job needs its expert; submit the songs as specialist jobs with --collect"));
  else if (kind == "eval")
    sub.kind = JobKind::kEval;
  else
    return fail(invalid_argument("--kind '" + kind + "': give specialist or eval"));
  sub.collect = args->has("collect");
  if (sub.collect && sub.kind != JobKind::kSpecialist)
    return fail(invalid_argument("--collect follows specialist jobs (not --kind " + kind + ")"));
  if ((args->has("set") || args->has("config")) && !sub.collect)
    return fail(invalid_argument("--set and --config give the dagger jobs' settings: they go with --collect"));
  auto config = config_from_args(*args, {[](const auto& kv) { return DaggerConfig::from_key_values(kv).status(); }});
  if (!config.ok()) return fail(config.status());
  for (const auto& [k, v] : *config)
    if (k.rfind("dagger.", 0) != 0 || k == "dagger.expert_job")
      return fail(invalid_argument("--set " + k + ": a queue's settings are dagger.* keys (not dagger.expert_job: " +
                                   "each dagger job's expert is its clip's specialist)"));
  sub.config = config->empty() ? std::string() : format_key_values(*config);
  sub.priority = static_cast<int32_t>(*priority);
  sub.target_f1 = static_cast<float>(*target);
  sub.step_budget = static_cast<uint64_t>(*steps);
  std::vector<SongRejection> rejected;
  std::set<std::string> ids;
  auto take = [&](Result<Song> song, const std::string& source) {
    if (!song.ok()) {
      rejected.push_back({source, song.status().message()});
    } else if (!ids.insert(song->song_id).second) {
      rejected.push_back({source, "the same song as another one of this submission (" + song->song_id + ")"});
    } else {
      sub.songs.push_back(std::move(song).value());
    }
  };
  for (const auto& p : args->positionals()) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(p, ec))
        if (e.path().extension() == ".mid") files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
      if (files.empty()) rejected.push_back({p, "directory has no *.mid files"});
      for (const auto& f : files) take(music::load_song(f, *stretch), f);
    } else {
      take(music::load_song(p, *stretch), p);
    }
  }
  for (const auto& b : builtins) {
    auto s = music::find_builtin_song(b, *stretch);
    if (s)
      take(*s, "builtin:" + b);
    else
      take(invalid_argument("no built-in song '" + b + "'"), "builtin:" + b);
  }
  for (const auto& r : rejected) std::fprintf(stderr, "rejected %s: %s\n", r.source.c_str(), r.reason.c_str());
  if (sub.songs.empty()) {
    std::fprintf(stderr, "pianola submit: no song to submit (every song was rejected)\n");
    return 1;
  }
  std::fprintf(stderr, "request id %s (%zu songs)\n", sub.request_id.c_str(), sub.songs.size());

  BusOptions bo = args->bus_options();
  bo.participant_name = "pianola-submit";
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  auto reply = scheduler::submit_queue(**bus, sub, *timeout);
  if (!reply.ok())
    return fail(
        Status(reply.status().code(), reply.status().message() + " (resend with --request-id " + sub.request_id + ")"));
  SubmissionReply r = std::move(reply).value();
  r.rejected.insert(r.rejected.begin(), rejected.begin(), rejected.end());
  if (args->has("json")) {
    std::printf("%s\n", to_json(r).c_str());
  } else if (r.error.empty()) {
    std::printf("queue %s: %u songs, %u jobs created (request %s)\n", r.queue_id.c_str(), r.songs_accepted,
                r.jobs_created, r.request_id.c_str());
    for (const auto& x : r.rejected) std::printf("  rejected %s: %s\n", x.source.c_str(), x.reason.c_str());
  }
  if (!r.error.empty()) {
    std::fprintf(stderr, "pianola submit: the scheduler refused the submission: %s\n", r.error.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

Command submit_command() { return {"submit", "send songs to the scheduler as one queue", &run}; }

}  // namespace pianola
