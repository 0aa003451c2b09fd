// `pianola dataset inspect | export` (common/dataset/commands.h).
#include <cstdio>
#include <memory>
#include <string>

#include "common/cli/args.h"
#include "common/dataset/commands.h"
#include "common/dataset/export.h"
#include "common/dataset/summary.h"

namespace pianola {
namespace {

constexpr const char* kInspectUsage =
    "inspect FILE|DIR... [--json]\n"
    "          read and verify every shard (*.h5, recursively; hidden files skipped) and print songs,\n"
    "          clips, shards, trajectories, steps, bytes on disk, the trajectories' F1 distribution,\n"
    "          the experts' F1 and the rounds (--json: one JSON object)\n";
constexpr const char* kExportUsage =
    "export IN... --out FILE.h5 [--obs-layout full]\n"
    "          write the shards as one robomimic-style HDF5 file readable without pianola:\n"
    "          data/demo_N/{obs, next_obs, actions (expert labels), executed_actions, rewards, dones}\n"
    "          with full observations (goal window rebuilt); data attrs total and env_args (JSON)\n";

const std::vector<FlagSpec> kInspectFlags = {{"json", false, "print one JSON object"},
                                             {"help", false, "show this help"}};
const std::vector<FlagSpec> kExportFlags = {
    {"out", true, "the file to write (replaced atomically)"},
    {"obs-layout", true, "how observations are stored: full (one [n, obs_dim] dataset; the only layout)"},
    {"help", false, "show this help"}};

int fail(const Status& st) {
  std::fprintf(stderr, "pianola dataset: %s\n", st.message().c_str());
  return 1;
}

int usage_error(const std::string& message, const char* usage) {
  std::fprintf(stderr, "pianola dataset: %s\nusage: pianola dataset %s", message.c_str(), usage);
  return 2;
}

int run_inspect(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kInspectFlags, false);
  if (!args.ok()) return usage_error(args.status().message(), kInspectUsage);
  if (args->has("help")) {
    std::printf("usage: pianola dataset %s\n%s", kInspectUsage, flag_help(kInspectFlags, false).c_str());
    return 0;
  }
  if (args->positionals().empty()) return usage_error("give a shard file or a directory of shards", kInspectUsage);
  auto summary = dataset::summarize(args->positionals());
  if (!summary.ok()) return fail(summary.status());
  const std::string text = args->has("json") ? dataset::summary_json(*summary) + "\n" : dataset::summary_text(*summary);
  std::fputs(text.c_str(), stdout);
  return 0;
}

int run_export(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kExportFlags, false);
  if (!args.ok()) return usage_error(args.status().message(), kExportUsage);
  if (args->has("help")) {
    std::printf("usage: pianola dataset %s\n%s", kExportUsage, flag_help(kExportFlags, false).c_str());
    return 0;
  }
  if (args->positionals().empty()) return usage_error("give the shards to export (files or directories)", kExportUsage);
  const auto out = args->get("out");
  if (!out || out->empty()) return usage_error("give --out FILE.h5", kExportUsage);
  if (const std::string layout = args->get_or("obs-layout", "full"); layout != "full")
    return usage_error("--obs-layout '" + layout + "' is not known; the layout is: full", kExportUsage);
  auto report = dataset::export_robomimic(args->positionals(), *out);
  if (!report.ok()) return fail(report.status());
  std::printf("exported %llu demos, %llu steps to %s", static_cast<unsigned long long>(report->demos),
              static_cast<unsigned long long>(report->steps), out->c_str());
  if (report->duplicates)
    std::printf(" (%llu duplicates skipped)", static_cast<unsigned long long>(report->duplicates));
  std::printf("\n");
  return 0;
}

std::string usage_text(const std::vector<DatasetSubcommand>& verbs) {
  std::string out = "usage: pianola dataset VERB ...   (pianola dataset VERB --help for its flags)\n\n";
  for (const auto& v : verbs) out += v.usage;
  return out;
}

std::string verb_names(const std::vector<DatasetSubcommand>& verbs) {
  std::string out;
  for (const auto& v : verbs) out += (out.empty() ? "" : ", ") + v.name;
  return out;
}

int run_dataset(const std::vector<DatasetSubcommand>& verbs, int argc, char** argv) {
  const std::string verb = argc >= 3 ? argv[2] : "";
  if (verb == "--help" || verb == "help") {
    std::fputs(usage_text(verbs).c_str(), stdout);
    return 0;
  }
  for (const auto& v : verbs)
    if (v.name == verb) return v.run(argc, argv);
  const std::string what = verb.empty() ? "give a verb" : "unknown verb '" + verb + "'";
  std::fprintf(stderr, "pianola dataset: %s; the verbs are: %s\n%s", what.c_str(), verb_names(verbs).c_str(),
               usage_text(verbs).c_str());
  return 2;
}

}  // namespace

std::vector<DatasetSubcommand> dataset_subcommands() {
  return {
      {"inspect", kInspectUsage, &run_inspect},
      {"export", kExportUsage, &run_export},
  };
}

Command dataset_command(std::vector<DatasetSubcommand> extra) {
  auto verbs = std::make_shared<std::vector<DatasetSubcommand>>(dataset_subcommands());
  verbs->insert(verbs->end(), extra.begin(), extra.end());
  return {"dataset", "RP1M++ datasets: inspect shards, export them for tools without pianola",
          [verbs](int argc, char** argv) { return run_dataset(*verbs, argc, argv); }};
}

}  // namespace pianola
