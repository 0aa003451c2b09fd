// `pianola ckpt list | pull JOB | serve DIR`: checkpoints over DDS, with no shared filesystem. serve
// runs a CheckpointStore (common/checkpoint/store.h) over DIR.
#include <charconv>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <unistd.h>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/store.h"
#include "common/checkpoint/transport.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/json.h"
#include "common/log.h"
#include "common/process.h"
#include "common/shutdown.h"
#include "common/text.h"
#include "common/tools/commands.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: pianola ckpt list [--wait S] [--json]\n"
    "       pianola ckpt pull JOB [--version V] --out FILE [--timeout S]\n"
    "       pianola ckpt serve DIR [--scan S]\n"
    "\n"
    "list    checkpoints available on the DDS domain: job, version, size, steps, age, origin\n"
    "pull    fetch a checkpoint over DDS (the newest version, or --version V), verify its hashes and\n"
    "        that it is a valid archive, then write it to FILE atomically; nothing is written on error\n"
    "serve   publish every valid checkpoint in DIR (DIR/<job>/v<version>.pnl, or DIR/*.pnl with\n"
    "        job_id and version in the archive's metadata), rescanning every S seconds (default 2)\n"
    "        for new, changed and removed files, until SIGINT/SIGTERM\n";

const std::vector<FlagSpec> kFlags = {
    {"wait", true, "list: seconds to listen before listing (default 3: Fast DDS may take that long to discover)"},
    {"json", false, "list: machine-readable output"},
    {"version", true, "pull: this version instead of the newest"},
    {"out", true, "pull: file to write"},
    {"timeout", true, "pull: give up after S seconds (default 30)"},
    {"scan", true, "serve: seconds between directory scans (default 2)"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("ckpt", st); }

int usage_error(const std::string& message) {
  std::fprintf(stderr, "pianola ckpt: %s\n%s", message.c_str(), kUsage);
  return 2;
}

std::chrono::milliseconds to_ms(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1000)); }

Result<double> positive_seconds(const Args& args, const std::string& flag, double fallback) {
  auto v = args.get_double(flag, fallback);
  if (!v.ok()) return v.status();
  if (!(*v > 0) || *v > 1e6) return invalid_argument("--" + flag + " must be a number of seconds > 0");
  return *v;
}

std::string human_age(double s) {
  char buf[32];
  if (s < 0) s = 0;
  if (s < 120)
    std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 7200)
    std::snprintf(buf, sizeof buf, "%.0fm", s / 60);
  else if (s < 172800)
    std::snprintf(buf, sizeof buf, "%.0fh", s / 3600);
  else
    std::snprintf(buf, sizeof buf, "%.0fd", s / 86400);
  return buf;
}

Result<std::unique_ptr<Bus>> open_bus(const Args& args, const std::string& name) {
  BusOptions bo = args.bus_options();
  bo.participant_name = name;
  return Bus::open(bo);
}

// ---- list -----------------------------------------------------------------------------------------

int list(const Args& args) {
  auto wait = args.get_double("wait", 3.0);
  if (!wait.ok()) return usage_error(wait.status().message());
  if (*wait < 0 || *wait > 1e6) return usage_error("--wait must be a number of seconds >= 0");
  auto bus = open_bus(args, "pianola-ckpt");
  if (!bus.ok()) return fail(bus.status());
  auto manifests = list_checkpoints(**bus, to_ms(*wait));
  if (!manifests.ok()) return fail(manifests.status());
  const double now = unix_now();
  if (args.has("json")) {
    std::printf("[");
    bool first = true;
    for (const auto& m : *manifests) {
      std::printf(
          "%s{\"job_id\":%s,\"version\":%llu,\"total_bytes\":%llu,\"num_chunks\":%u,\"chunk_bytes\":%u,"
          "\"sha256\":%s,\"learner_steps\":%llu,\"env_steps\":%llu,\"created_unix_s\":%.3f,\"age_s\":%.3f,"
          "\"origin\":%s}",
          first ? "" : ",", json_quote(m.job_id).c_str(), static_cast<unsigned long long>(m.version),
          static_cast<unsigned long long>(m.total_bytes), m.num_chunks, m.chunk_bytes, json_quote(m.sha256).c_str(),
          static_cast<unsigned long long>(m.learner_steps), static_cast<unsigned long long>(m.env_steps),
          m.created_unix_s, now - m.created_unix_s, json_quote(m.origin).c_str());
      first = false;
    }
    std::printf("]\n");
    return 0;
  }
  const BusOptions& bo = (*bus)->options();
  if (manifests->empty()) {
    std::printf("no checkpoints seen on domain %u (%s) within %.1f s\n", bo.domain,
                std::string(vendor_name(bo.vendor)).c_str(), *wait);
    return 0;
  }
  std::printf("%-24s %8s %10s %12s %12s %6s  %s\n", "JOB", "VERSION", "SIZE", "STEPS", "ENV_STEPS", "AGE", "ORIGIN");
  for (const auto& m : *manifests)
    std::printf("%-24s %8llu %10s %12llu %12llu %6s  %s\n", m.job_id.c_str(),
                static_cast<unsigned long long>(m.version), human_bytes(m.total_bytes).c_str(),
                static_cast<unsigned long long>(m.learner_steps), static_cast<unsigned long long>(m.env_steps),
                human_age(now - m.created_unix_s).c_str(), m.origin.c_str());
  return 0;
}

// ---- pull -----------------------------------------------------------------------------------------

int pull(const Args& args) {
  const auto& pos = args.positionals();
  if (pos.size() != 2) return usage_error("pull: give one JOB");
  const std::string& job = pos[1];
  auto out = args.get("out");
  if (!out || out->empty()) return usage_error("pull: --out FILE is required");
  std::optional<uint64_t> version;
  if (auto v = args.get("version")) {
    auto parsed = parse_u64(*v, "--version");
    if (!parsed.ok()) return usage_error(parsed.status().message());
    version = *parsed;
  }
  auto timeout = positive_seconds(args, "timeout", 30.0);
  if (!timeout.ok()) return usage_error(timeout.status().message());

  auto bus = open_bus(args, "pianola-ckpt");
  if (!bus.ok()) return fail(bus.status());
  CheckpointManifest m;
  auto bytes = pull_checkpoint(**bus, job, version, to_ms(*timeout), &m);
  if (!bytes.ok()) return fail(bytes.status().with_context("nothing written to " + *out));
  const std::string what = "checkpoint '" + job + "' v" + std::to_string(m.version);
  // Hashes prove the bytes are what was published; the archive check proves they are a checkpoint.
  auto archive = decode_archive(*bytes, what);
  if (!archive.ok())
    return fail(
        corrupt(archive.status().message() + "; it arrived intact, so the publisher's file (" + m.origin + ") is bad")
            .with_context("nothing written to " + *out));
  if (Status st = write_file_atomic(*out, *bytes); !st.ok()) return fail(st);
  std::printf("pulled %s (%s, %u chunk%s, %llu learner steps, from %s) to %s\n", what.c_str(),
              human_bytes(m.total_bytes).c_str(), m.num_chunks, m.num_chunks == 1 ? "" : "s",
              static_cast<unsigned long long>(m.learner_steps), m.origin.c_str(), out->c_str());
  return 0;
}

// ---- serve ----------------------------------------------------------------------------------------

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g s", s);
  return buf;
}

int serve(const Args& args) {
  const auto& pos = args.positionals();
  if (pos.size() != 2) return usage_error("serve: give one DIR");
  const fs::path dir = pos[1];
  auto scan = positive_seconds(args, "scan", 2.0);
  if (!scan.ok()) return usage_error(scan.status().message());
  std::error_code ec;
  // A store may start before the first checkpoint is written (`pianola up`, `train`): a missing
  // directory is created; a path that exists but is not a directory is an error.
  if (!fs::exists(dir, ec)) fs::create_directories(dir, ec);
  if (!fs::is_directory(dir, ec))
    return fail(not_found("serve: " + dir.string() + " is not a directory" + (ec ? " (" + ec.message() + ")" : "")));

  ShutdownSignal stop;  // before any DDS thread starts
  auto bus = open_bus(args, "pianola-ckpt-serve");
  if (!bus.ok()) return fail(bus.status());
  const std::string origin = "ckpt-serve@" + host_name() + ":" + std::to_string(::getpid());
  auto publisher = CheckpointPublisher::create(**bus, origin, 0);
  if (!publisher.ok()) return fail(publisher.status());
  {
    CheckpointStore store(dir, **publisher);
    const BusOptions& bo = (*bus)->options();
    log_line(LogLevel::kInfo, "ckpt serve",
             "serving " + dir.string() + " on domain " + std::to_string(bo.domain) + " (" +
                 std::string(vendor_name(bo.vendor)) + "), rescanning every " + seconds_text(*scan));
    do {
      store.scan();
    } while (!stop.wait_for(to_ms(*scan)));
    log_line(LogLevel::kInfo, "ckpt serve", "stopping: " + std::to_string(store.served()) + " checkpoints served");
  }
  publisher->reset();  // writers before the bus
  return 0;
}

int run_ckpt(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 2, kFlags, true);
  if (!args.ok()) return usage_error(args.status().message());
  const auto& pos = args->positionals();
  if (args->has("help") || pos.empty()) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str());
    return pos.empty() && !args->has("help") ? 2 : 0;
  }
  const std::string& verb = pos[0];
  if (verb == "list") return pos.size() == 1 ? list(*args) : usage_error("list takes no arguments");
  if (verb == "pull") return pull(*args);
  if (verb == "serve") return serve(*args);
  return usage_error("unknown verb '" + verb + "'");
}

}  // namespace

Command ckpt_command() { return {"ckpt", "list, pull and serve checkpoints over DDS", &run_ckpt}; }

}  // namespace pianola
