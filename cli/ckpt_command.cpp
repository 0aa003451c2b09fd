// `pianola ckpt list | pull JOB | serve DIR`: checkpoints over DDS, with no shared filesystem.
//
// serve's directory layout (both are accepted at once):
//   DIR/<job>/v<version>.pnl   job and version from the path; the archive's "job_id" and "version"
//                              metadata, when present, must agree with it
//   DIR/<name>.pnl             job and version from the archive's "job_id" and "version" metadata
// learner_steps and env_steps come from the metadata keys of the same names (0 when absent). Hidden
// files (write_file_atomic's temporaries) and anything else are ignored. A file that is not a valid
// archive is skipped with one log line until it changes; a removed file's version is withdrawn.
#include <charconv>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <unistd.h>

#include "cli/commands.h"
#include "cli/job_args.h"
#include "common/archive.h"
#include "common/args.h"
#include "common/checkpoint_transport.h"
#include "common/json.h"
#include "common/log.h"
#include "common/process.h"
#include "common/shutdown.h"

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

Result<uint64_t> parse_u64(const std::string& text, const std::string& what) {
  uint64_t v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size())
    return invalid_argument(what + " '" + text + "' is not a whole number >= 0");
  return v;
}

std::string human_bytes(uint64_t n) {
  char buf[32];
  if (n < 1024)
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(n));
  else if (n < (1ull << 20))
    std::snprintf(buf, sizeof buf, "%.1f KiB", static_cast<double>(n) / 1024.0);
  else if (n < (1ull << 30))
    std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(n) / (1 << 20));
  else
    std::snprintf(buf, sizeof buf, "%.2f GiB", static_cast<double>(n) / (1 << 30));
  return buf;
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

struct FileState {
  fs::file_time_type mtime{};
  uintmax_t size = 0;
  std::optional<std::pair<std::string, uint64_t>> served;  // what this file is published as
};

// Publishes the checkpoint files of one directory; see the layout at the top of this file.
class Store {
 public:
  Store(fs::path dir, CheckpointPublisher& publisher) : dir_(std::move(dir)), publisher_(publisher) {}

  void scan() {
    std::set<std::string> present;
    for (const auto& [path, job] : candidates()) {
      present.insert(path);
      std::error_code ec;
      const auto mtime = fs::last_write_time(path, ec);
      const auto size = ec ? 0 : fs::file_size(path, ec);
      if (ec) continue;  // vanished between listing and stat: the next scan sees
      auto it = files_.find(path);
      if (it != files_.end() && it->second.mtime == mtime && it->second.size == size) continue;
      FileState fresh{mtime, size, std::nullopt};
      if (it != files_.end() && it->second.served) withdraw(*it->second.served, path + " changed");
      fresh.served = load(path, job);
      files_[path] = fresh;
    }
    for (auto it = files_.begin(); it != files_.end();) {
      if (present.count(it->first)) {
        ++it;
        continue;
      }
      if (it->second.served) withdraw(*it->second.served, it->first + " was removed");
      it = files_.erase(it);
    }
  }

  size_t served() const { return owner_.size(); }

 private:
  using Key = std::pair<std::string, uint64_t>;

  // path -> job from the directory name ("" for files directly in DIR).
  std::map<std::string, std::string> candidates() {
    std::map<std::string, std::string> out;
    std::error_code ec;
    fs::directory_iterator top(dir_, ec), end;
    if (ec) {
      if (!dir_error_logged_)
        log_line(LogLevel::kError, "ckpt serve", "cannot read " + dir_.string() + ": " + ec.message());
      dir_error_logged_ = true;
      return out;
    }
    dir_error_logged_ = false;
    auto wanted = [](const fs::path& p) {
      const std::string name = p.filename().string();
      return !name.empty() && name[0] != '.' && p.extension() == ".pnl";
    };
    for (; top != end; top.increment(ec)) {
      if (ec) break;
      const fs::path& p = top->path();
      if (p.filename().string().rfind('.', 0) == 0) continue;
      std::error_code e2;
      if (top->is_regular_file(e2) && wanted(p)) {
        out[p.string()] = "";
      } else if (top->is_directory(e2)) {
        fs::directory_iterator sub(p, e2);
        for (; !e2 && sub != end; sub.increment(e2)) {
          std::error_code e3;
          if (sub->is_regular_file(e3) && wanted(sub->path())) out[sub->path().string()] = p.filename().string();
        }
      }
    }
    return out;
  }

  // Logs why `path` is not served; returns nullopt for load()'s convenience.
  std::nullopt_t skip(const std::string& path, const std::string& why) {
    // Archive and file errors already start with the path.
    const std::string text = why.rfind(path + ": ", 0) == 0 ? why.substr(path.size() + 2) : why;
    log_line(LogLevel::kWarn, "ckpt serve", "skipping " + path + ": " + text);
    return std::nullopt;
  }

  void withdraw(const Key& key, const std::string& why) {
    (void)publisher_.withdraw(key.first, key.second);
    owner_.erase(key);
    log_line(LogLevel::kInfo, "ckpt serve", "withdrew '" + key.first + "' v" + std::to_string(key.second) + ": " + why);
  }

  // Reads, checks and publishes one file; returns what it is published as, or nullopt (logged).
  std::optional<Key> load(const std::string& path, const std::string& dir_job) {
    auto bytes = read_file(path);
    if (!bytes.ok()) return skip(path, bytes.status().message());
    auto archive = decode_archive(*bytes, path);
    if (!archive.ok()) return skip(path, archive.status().message());
    const auto& md = archive->metadata;
    auto meta = [&](const std::string& key) -> std::optional<std::string> {
      auto it = md.find(key);
      return it == md.end() ? std::nullopt : std::optional<std::string>(it->second);
    };
    Key key;
    if (!dir_job.empty()) {
      const auto v = checkpoint_file_version(fs::path(path).filename().string());
      if (!v) return skip(path, "the name is not v<version>.pnl (layout: DIR/<job>/v<version>.pnl)");
      key = {dir_job, *v};
      if (auto j = meta("job_id"); j && *j != dir_job)
        return skip(path, "its metadata says job_id '" + *j + "', its directory says '" + dir_job + "'");
      if (auto mv = meta("version"); mv && *mv != std::to_string(*v))
        return skip(path, "its metadata says version " + *mv + ", its name says " + std::to_string(*v));
    } else {
      auto j = meta("job_id");
      auto mv = meta("version");
      if (!j || j->empty() || !mv)
        return skip(path,
                    "a checkpoint directly in DIR needs job_id and version in its metadata "
                    "(or put it at DIR/<job>/v<version>.pnl)");
      auto v = parse_u64(*mv, "metadata version");
      if (!v.ok()) return skip(path, v.status().message());
      key = {*j, *v};
    }
    uint64_t steps[2] = {0, 0};
    const char* names[2] = {"learner_steps", "env_steps"};
    for (int i = 0; i < 2; ++i) {
      if (auto s = meta(names[i])) {
        auto n = parse_u64(*s, std::string("metadata ") + names[i]);
        if (!n.ok()) return skip(path, n.status().message());
        steps[i] = *n;
      }
    }
    if (auto it = owner_.find(key); it != owner_.end() && it->second != path)
      return skip(path, "'" + key.first + "' v" + std::to_string(key.second) + " is already served from " + it->second);
    if (Status st = publisher_.publish(key.first, key.second, steps[0], steps[1], *bytes); !st.ok()) {
      log_line(LogLevel::kError, "ckpt serve", "could not publish " + path + ": " + st.message());
      return std::nullopt;
    }
    owner_[key] = path;
    log_line(LogLevel::kInfo, "ckpt serve",
             "serving '" + key.first + "' v" + std::to_string(key.second) + " (" + human_bytes(bytes->size()) +
                 ") from " + path);
    return key;
  }

  fs::path dir_;
  CheckpointPublisher& publisher_;
  std::map<std::string, FileState> files_;
  std::map<Key, std::string> owner_;  // served version -> its file
  bool dir_error_logged_ = false;
};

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
    Store store(dir, **publisher);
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
