// `pianola dataset record DIR` (common/dataset/record_command.h): a thin main over run_recorder.
#include "common/dataset/record_command.h"

#include <cstdio>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dataset/recorder.h"
#include "common/json.h"

namespace pianola {
namespace {

constexpr const char* kRecordUsage =
    "record DIR [--recorder-id NAME] [--flush-s S] [--flush-trajectories N] [--trajectories N] [DDS flags]\n"
    "          record every dagger job's relabelled trajectories from the collectors (pianola/dagger/steps)\n"
    "          into DIR/<job>/shard-*.h5, each file written whole and renamed; acknowledge them to the\n"
    "          collectors and the student's learner; trajectories already in DIR are not written again.\n"
    "          Runs until Ctrl-C (or N trajectories), flushing before it exits\n";

const std::vector<FlagSpec> kRecordFlags = {
    {"recorder-id", true, "unique name (default recorder@host:pid)"},
    {"flush-s", true, "seconds a finished trajectory waits for the disk (default 2)"},
    {"flush-trajectories", true, "or until this many of one job are finished (default 16)"},
    {"trajectories", true, "exit after recording N trajectories (default 0: until stopped)"},
    {"help", false, "show this help"}};

int fail(const Status& st) {
  std::fprintf(stderr, "pianola dataset record: %s\n", st.message().c_str());
  return 1;
}

int usage_error(const std::string& message) {
  std::fprintf(stderr, "pianola dataset record: %s\nusage: pianola dataset %s", message.c_str(), kRecordUsage);
  return 2;
}

int run_record(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kRecordFlags, true);
  if (!args.ok()) return usage_error(args.status().message());
  if (args->has("help")) {
    std::printf("usage: pianola dataset %s\n%s", kRecordUsage, flag_help(kRecordFlags, true).c_str());
    return 0;
  }
  if (args->positionals().size() != 1) return usage_error("give one directory to record into");
  auto flush_s = args->get_double("flush-s", 2.0);
  auto flush_n = args->get_int("flush-trajectories", 16, 1, 1000000);
  auto total = args->get_int("trajectories", 0, 0, 1LL << 40);
  for (const Status& st : {flush_s.status(), flush_n.status(), total.status()})
    if (!st.ok()) return usage_error(st.message());
  if (!(*flush_s > 0 && *flush_s <= 3600)) return usage_error("--flush-s must be in (0, 3600]");
  dataset::RecorderOptions o;
  o.dir = args->positionals()[0];
  o.recorder_id = args->get_or("recorder-id", process_id("recorder"));
  o.flush_s = *flush_s;
  o.flush_trajectories = static_cast<int>(*flush_n);
  o.max_trajectories = *total;
  BusOptions bo = args->bus_options();
  bo.participant_name = o.recorder_id;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  ShutdownSignal shutdown;
  auto report = dataset::run_recorder(**bus, o, shutdown);
  if (!report.ok()) return fail(report.status());
  std::printf(
      "{\"dir\":%s,\"trajectories\":%llu,\"steps\":%llu,\"shards\":%llu,\"duplicates\":%llu,\"refused\":%llu,"
      "\"abandoned\":%llu,\"existing\":%llu}\n",
      json_quote(o.dir).c_str(), static_cast<unsigned long long>(report->trajectories),
      static_cast<unsigned long long>(report->steps), static_cast<unsigned long long>(report->shards),
      static_cast<unsigned long long>(report->duplicates), static_cast<unsigned long long>(report->refused),
      static_cast<unsigned long long>(report->abandoned), static_cast<unsigned long long>(report->existing));
  return 0;
}

}  // namespace

DatasetSubcommand dataset_record_subcommand() { return {"record", kRecordUsage, &run_record}; }

}  // namespace pianola
