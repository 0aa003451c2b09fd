// pianola bench dataset (bench_dataset.h). Each round writes the shard with the product writer and,
// right after, the same float bytes as one contiguous, uncompressed HDF5 dataset (close and fsync of
// file and directory in both, so both are durable writes) into the same directory; the figures are
// medians over the rounds, with the range.
#include "common/dataset/bench/bench_dataset.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fcntl.h>
#include <filesystem>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "common/cli/args.h"
#include "common/dataset/bench/synthetic.h"
#include "common/dataset/dataset.h"
#include "common/dataset/h5.h"
#include "common/dataset/sampler.h"

namespace pianola {
namespace {

using dataset::Trajectory;

constexpr const char* kUsage =
    "usage: pianola bench dataset [--trajectories N] [--steps N] [--rounds R] [--batches B] [--dir DIR] [--json]\n"
    "\n"
    "Writes N synthetic trajectories (default 20 x 550 steps, Shadow-sized, values drawn like a rollout)\n"
    "as one RP1M++ shard and, alternately, the same float bytes as a raw contiguous HDF5 dataset into\n"
    "DIR (default: a fresh directory under the system's temporary directory, removed afterwards), R times\n"
    "(default 3); reads the shard back; draws B batches of 256 windows (To 2, Tp 4) from it.\n";

const std::vector<FlagSpec> kFlags = {
    {"trajectories", true, "trajectories in the shard (default 20)"},
    {"steps", true, "steps per trajectory (default 550)"},
    {"rounds", true, "write rounds (default 3)"},
    {"batches", true, "sampler batches of 256 (default 200)"},
    {"dir", true, "directory to write into (default: a temporary directory)"},
    {"json", false, "print one JSON object"},
    {"help", false, "show this help"},
};

constexpr double kClips = 2091, kTrajectoriesPerClip = 500, kStepsPerTrajectory = 550;  // RP1M++ scale

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

uint64_t file_size(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? static_cast<uint64_t>(st.st_size) : 0;
}

Status fsync_path(const std::string& path, bool dir) {
  const int fd = ::open(path.c_str(), dir ? O_RDONLY | O_DIRECTORY : O_RDWR);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    return internal_error("cannot fsync " + path);
  }
  ::close(fd);
  return Status::success();
}

// Every float of the shard (what the writer stores), in one buffer.
std::vector<float> payload(const std::vector<Trajectory>& ts) {
  std::vector<float> out;
  for (const Trajectory& t : ts) {
    for (const auto* v : {&t.states, &t.expert_actions, &t.actions, &t.rewards, &t.step_f1})
      out.insert(out.end(), v->begin(), v->end());
  }
  return out;
}

// The baseline: `floats` as one contiguous, unfiltered dataset, closed and fsynced.
Status raw_write(const std::string& path, const std::vector<float>& floats, const std::string& dir) {
  auto f = dataset::h5::create_file(path);
  if (!f.ok()) return f.status();
  PIANOLA_RETURN_IF_ERROR(dataset::h5::write_column(f->get(), "/raw", floats.data(), floats.size(), 0, {0, 0}));
  if (!f->close()) return internal_error("cannot close " + path);
  PIANOLA_RETURN_IF_ERROR(fsync_path(path, false));
  return fsync_path(dir, true);
}

struct Figures {
  uint64_t trajectories = 0, steps = 0, shard_bytes = 0, payload_bytes = 0;
  double naive_bytes_per_step = 0;
  uint64_t obs_dim = 0, action_dim = 0;
  std::vector<double> write_s, raw_s;
  double read_s = 0, sample_s = 0;
  uint64_t samples = 0;
  std::vector<std::pair<std::string, uint64_t>> columns;  // stored bytes per dataset
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

// Stored (compressed) bytes of each step dataset of the shard.
std::vector<std::pair<std::string, uint64_t>> column_bytes(const std::string& path) {
  std::vector<std::pair<std::string, uint64_t>> out;
  auto f = dataset::h5::open_file(path, false);
  if (!f.ok()) return out;
  for (const char* name : {"/steps/state", "/steps/expert_action", "/steps/action", "/steps/reward", "/steps/f1",
                           "/trajectories/final_state", "/song/note_onset_s"}) {
    dataset::h5::Id d(H5Dopen2(f->get(), name, H5P_DEFAULT), H5Dclose);
    if (d.valid()) out.emplace_back(name, H5Dget_storage_size(d.get()));
  }
  return out;
}

Status run_writes(const std::string& dir, const dataset::ShardInfo& info, const std::vector<Trajectory>& ts, int rounds,
                  Figures& fig) {
  const std::string shard = dir + "/bench.h5", raw = dir + "/raw.h5";
  const std::vector<float> floats = payload(ts);
  fig.payload_bytes = floats.size() * sizeof(float);
  for (int r = 0; r < rounds; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    PIANOLA_RETURN_IF_ERROR(dataset::write_shard(shard, info, ts));
    fig.write_s.push_back(seconds_since(t0));
    t0 = std::chrono::steady_clock::now();
    PIANOLA_RETURN_IF_ERROR(raw_write(raw, floats, dir));
    fig.raw_s.push_back(seconds_since(t0));
  }
  fig.shard_bytes = file_size(shard);
  fig.columns = column_bytes(shard);
  return Status::success();
}

Status run_reads(const std::string& dir, int batches, Figures& fig) {
  auto t0 = std::chrono::steady_clock::now();
  auto shard = dataset::read_shard(dir + "/bench.h5");
  if (!shard.ok()) return shard.status();
  fig.read_s = seconds_since(t0);
  std::vector<dataset::Shard> shards;
  shards.push_back(std::move(*shard));
  auto sampler = dataset::WindowSampler::create(std::move(shards), {2, 4, 1});
  if (!sampler.ok()) return sampler.status();
  dataset::WindowBatch batch;
  sampler->sample(256, batch);  // warm-up: allocation
  t0 = std::chrono::steady_clock::now();
  for (int b = 0; b < batches; ++b) sampler->sample(256, batch);
  fig.sample_s = seconds_since(t0);
  fig.samples = static_cast<uint64_t>(batches) * 256;
  return Status::success();
}

void print_text(const Figures& f) {
  const double steps = static_cast<double>(f.steps), per_step = static_cast<double>(f.shard_bytes) / steps;
  const double w = median(f.write_s), r = median(f.raw_s), mb = static_cast<double>(f.payload_bytes) / 1e6;
  const double projection = per_step * kClips * kTrajectoriesPerClip * kStepsPerTrajectory;
  std::printf("data: %llu trajectories, %llu steps, %.2f MB of floats (synthetic, Shadow-sized)\n",
              static_cast<unsigned long long>(f.trajectories), static_cast<unsigned long long>(f.steps), mb);
  std::printf("bytes per step:   %8.1f  (%.4f of the naive %.0f-byte float32 record; target <= 0.1)\n", per_step,
              per_step / f.naive_bytes_per_step, f.naive_bytes_per_step);
  for (const auto& [name, bytes] : f.columns)
    std::printf("  %-26s %8.1f bytes per step\n", name.c_str(), static_cast<double>(bytes) / steps);
  std::printf("RP1M++ scale:     %8.2f TB for 2,091 clips x 500 trajectories x 550 steps (naive: %.2f TB)\n",
              projection / 1e12, f.naive_bytes_per_step * kClips * kTrajectoriesPerClip * kStepsPerTrajectory / 1e12);
  std::printf("write:            %8.1f MB/s of floats, %.0f steps/s (median of %zu; %.3f-%.3f s)\n", mb / w, steps / w,
              f.write_s.size(), *std::min_element(f.write_s.begin(), f.write_s.end()),
              *std::max_element(f.write_s.begin(), f.write_s.end()));
  std::printf("raw HDF5 write:   %8.1f MB/s (contiguous, uncompressed, same bytes, same directory; %.3f-%.3f s)\n",
              mb / r, *std::min_element(f.raw_s.begin(), f.raw_s.end()),
              *std::max_element(f.raw_s.begin(), f.raw_s.end()));
  std::printf("write / raw:      %8.3f\n", r / w);
  std::printf("read + verify:    %8.0f steps/s (%.1f MB/s of floats)\n", steps / f.read_s, mb / f.read_s);
  std::printf("sampler:          %8.0f windows/s (batch 256, To 2, Tp 4: %.1f MB/s of floats out)\n",
              static_cast<double>(f.samples) / f.sample_s,
              static_cast<double>(f.samples * (2 * f.obs_dim + 4 * f.action_dim) * 4) / 1e6 / f.sample_s);
  std::printf("sampler / read:   %8.3f\n", static_cast<double>(f.samples) / f.sample_s / (steps / f.read_s));
}

void print_json(const Figures& f) {
  const double steps = static_cast<double>(f.steps), per_step = static_cast<double>(f.shard_bytes) / steps;
  const double w = median(f.write_s), r = median(f.raw_s), mb = static_cast<double>(f.payload_bytes) / 1e6;
  std::printf(
      "{\"trajectories\":%llu,\"steps\":%llu,\"shard_bytes\":%llu,\"bytes_per_step\":%.2f,"
      "\"naive_bytes_per_step\":%.0f,\"bytes_ratio\":%.5f,\"projection_tb\":%.4f,\"write_mb_s\":%.2f,"
      "\"write_steps_s\":%.1f,\"raw_write_mb_s\":%.2f,\"write_over_raw\":%.4f,\"read_steps_s\":%.1f,"
      "\"sampler_windows_s\":%.1f,\"sampler_over_read\":%.4f}\n",
      static_cast<unsigned long long>(f.trajectories), static_cast<unsigned long long>(f.steps),
      static_cast<unsigned long long>(f.shard_bytes), per_step, f.naive_bytes_per_step,
      per_step / f.naive_bytes_per_step, per_step * kClips * kTrajectoriesPerClip * kStepsPerTrajectory / 1e12, mb / w,
      steps / w, mb / r, r / w, steps / f.read_s, static_cast<double>(f.samples) / f.sample_s,
      static_cast<double>(f.samples) / f.sample_s / (steps / f.read_s));
}

}  // namespace

int bench_dataset_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, false);
  if (!args.ok() || args->has("help")) {
    if (!args.ok()) std::fprintf(stderr, "pianola bench dataset: %s\n", args.status().message().c_str());
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return args.ok() ? 0 : 2;
  }
  auto count = args->get_int("trajectories", 20, 1, 100000);
  auto steps = args->get_int("steps", 550, 1, 100000);
  auto rounds = args->get_int("rounds", 3, 1, 1000);
  auto batches = args->get_int("batches", 200, 1, 1000000);
  for (const Status& st : {count.status(), steps.status(), rounds.status(), batches.status()}) {
    if (!st.ok()) {
      std::fprintf(stderr, "pianola bench dataset: %s\n", st.message().c_str());
      return 2;
    }
  }
  std::string dir = args->get_or("dir", "");
  const bool temporary = dir.empty();
  std::error_code ec;
  if (temporary)
    dir = (std::filesystem::temp_directory_path(ec) / ("pianola-bench-dataset-" + std::to_string(getpid()))).string();
  std::filesystem::create_directories(dir, ec);
  const dataset::ShardInfo info = dataset::synthetic_info(static_cast<int>(*steps));
  const auto ts = dataset::synthetic_trajectories(info, static_cast<int>(*count), static_cast<int>(*steps), 1);
  Figures fig;
  fig.trajectories = ts.size();
  fig.steps = static_cast<uint64_t>(*count) * static_cast<uint64_t>(*steps);
  fig.obs_dim = kGoalDim + info.state_dim;
  fig.action_dim = info.action_dim;
  fig.naive_bytes_per_step = 4.0 * static_cast<double>(2 * fig.obs_dim + fig.action_dim + 1);
  Status st = run_writes(dir, info, ts, static_cast<int>(*rounds), fig);
  if (st.ok()) st = run_reads(dir, static_cast<int>(*batches), fig);
  if (temporary) std::filesystem::remove_all(dir, ec);
  if (!st.ok()) {
    std::fprintf(stderr, "pianola bench dataset: %s\n", st.message().c_str());
    return 1;
  }
  args->has("json") ? print_json(fig) : print_text(fig);
  return 0;
}

}  // namespace pianola
