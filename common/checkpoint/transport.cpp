#include "common/checkpoint/transport.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iterator>
#include <limits>
#include <mutex>
#include <thread>
#include <utility>

#include "common/process.h"
#include "common/sha256.h"

namespace pianola {
namespace {

using VersionKey = std::pair<std::string, uint64_t>;

std::string hex(const std::array<uint8_t, 32>& digest) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(64);
  for (uint8_t b : digest) {
    out += kDigits[b >> 4];
    out += kDigits[b & 15];
  }
  return out;
}

std::string describe(const std::string& job_id, uint64_t version) {
  return "checkpoint '" + job_id + "' v" + std::to_string(version);
}

std::string seconds(std::chrono::milliseconds ms) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", static_cast<double>(ms.count()) / 1000.0);
  return buf;
}

// Bytes of chunk `index` of a file of `total` bytes cut into `chunk_bytes` pieces.
uint64_t chunk_size(uint64_t total, uint32_t chunk_bytes, uint32_t index) {
  const uint64_t start = static_cast<uint64_t>(index) * chunk_bytes;
  return std::min<uint64_t>(chunk_bytes, total - start);
}

// Cuts `bytes` into chunks, handing each to `emit` in order, and returns the manifest describing
// them. One pass over the data: the whole-file hash is computed as the chunks go by.
Result<CheckpointManifest> cut(const std::string& job_id, uint64_t version, uint64_t learner_steps, uint64_t env_steps,
                               std::span<const uint8_t> bytes, const std::string& origin, uint32_t chunk_bytes,
                               const std::function<Status(const CheckpointChunk&, uint32_t num_chunks)>& emit) {
  PIANOLA_CHECK(chunk_bytes > 0);
  const uint64_t n = (bytes.size() + chunk_bytes - 1) / chunk_bytes;
  const uint64_t max_chunks = static_cast<uint64_t>(qos_spec(QosProfile::kCheckpoints).max_instances);
  if (n > max_chunks)
    return invalid_argument(describe(job_id, version) + " has " + std::to_string(bytes.size()) + " bytes, more than " +
                            std::to_string(max_chunks) + " chunks of " + std::to_string(chunk_bytes) +
                            " bytes (the checkpoints QoS profile's max_instances)");
  CheckpointManifest m;
  m.job_id = job_id;
  m.version = version;
  m.total_bytes = bytes.size();
  m.chunk_bytes = chunk_bytes;
  m.num_chunks = static_cast<uint32_t>(n);
  m.learner_steps = learner_steps;
  m.env_steps = env_steps;
  m.origin = origin;
  m.chunk_sha256.reserve(n);
  Sha256 whole;
  CheckpointChunk c;
  c.job_id = job_id;
  c.version = version;
  for (uint32_t i = 0; i < m.num_chunks; ++i) {
    const auto piece = bytes.subspan(static_cast<size_t>(i) * chunk_bytes, chunk_size(bytes.size(), chunk_bytes, i));
    whole.update(piece);
    m.chunk_sha256.push_back(sha256_hex(piece));
    c.index = i;
    c.data.assign(piece.begin(), piece.end());
    PIANOLA_RETURN_IF_ERROR(emit(c, m.num_chunks));
  }
  m.sha256 = hex(whole.finish());
  m.created_unix_s = unix_now();
  return m;
}

}  // namespace

// ---- publishing ---------------------------------------------------------------------------------

struct CheckpointPublisher::Impl {
  // The writers of one published version; destroying them unregisters its instances.
  struct Writers {
    Publisher<CheckpointChunk> chunks;
    Publisher<CheckpointManifest> manifest;
  };

  Impl(Bus& b, std::string o, int k) : bus(b), origin(std::move(o)), keep_versions(k) {}

  Bus& bus;
  const std::string origin;
  const int keep_versions;
  mutable std::mutex mu;
  std::map<VersionKey, Writers> served;  // guarded by mu
};

std::string checkpoint_file_path(const std::string& dir, const std::string& job_id, uint64_t version) {
  return (std::filesystem::path(dir) / job_id / ("v" + std::to_string(version) + ".pnl")).string();
}

std::optional<uint64_t> checkpoint_file_version(const std::string& file_name) {
  constexpr std::string_view kExt = ".pnl";
  if (file_name.size() < 2 + kExt.size() || file_name[0] != 'v' ||
      file_name.compare(file_name.size() - kExt.size(), kExt.size(), kExt) != 0)
    return std::nullopt;
  const char* begin = file_name.data() + 1;
  const char* end = file_name.data() + file_name.size() - kExt.size();
  uint64_t v = 0;
  auto [ptr, ec] = std::from_chars(begin, end, v);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  return v;
}

Result<std::unique_ptr<CheckpointPublisher>> CheckpointPublisher::create(Bus& bus, std::string origin,
                                                                         int keep_versions) {
  return std::unique_ptr<CheckpointPublisher>(
      new CheckpointPublisher(std::make_unique<Impl>(bus, std::move(origin), keep_versions)));
}

CheckpointPublisher::CheckpointPublisher(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CheckpointPublisher::~CheckpointPublisher() = default;

Status CheckpointPublisher::publish(const std::string& job_id, uint64_t version, uint64_t learner_steps,
                                    uint64_t env_steps, std::span<const uint8_t> bytes) {
  if (job_id.empty()) return invalid_argument("publishing a checkpoint: the job id is empty");
  if (bytes.empty()) return invalid_argument("publishing " + describe(job_id, version) + ": the file is empty");
  std::lock_guard lock(impl_->mu);
  const VersionKey key{job_id, version};
  impl_->served.erase(key);  // a republished version replaces the old one (its writers go first)

  auto chunks = impl_->bus.publisher<CheckpointChunk>(topics::kCheckpointChunks);
  if (!chunks.ok()) return chunks.status().with_context("publishing " + describe(job_id, version));
  auto manifest = cut(job_id, version, learner_steps, env_steps, bytes, impl_->origin, kCheckpointChunkBytes,
                      [&](const CheckpointChunk& c, uint32_t n) {
                        return chunks->write(c).with_context("publishing " + describe(job_id, version) + ": chunk " +
                                                             std::to_string(c.index) + " of " + std::to_string(n));
                      });
  if (!manifest.ok()) return manifest.status();
  // The manifest goes last: a reader that sees it can expect the chunks.
  auto mw = impl_->bus.publisher<CheckpointManifest>(topics::kCheckpointManifests);
  if (!mw.ok()) return mw.status().with_context("publishing " + describe(job_id, version));
  PIANOLA_RETURN_IF_ERROR(mw->write(*manifest).with_context("publishing the manifest of " + describe(job_id, version)));
  impl_->served[key] = Impl::Writers{std::move(chunks).value(), std::move(mw).value()};

  if (impl_->keep_versions > 0) {
    // Versions of this job, lowest first (the map is sorted by job, then version).
    std::vector<VersionKey> mine;
    for (const auto& [k, w] : impl_->served)
      if (k.first == job_id) mine.push_back(k);
    const size_t keep = static_cast<size_t>(impl_->keep_versions);
    for (size_t i = 0; i + keep < mine.size(); ++i) impl_->served.erase(mine[i]);
  }
  return Status::success();
}

Status CheckpointPublisher::withdraw(const std::string& job_id, uint64_t version) {
  std::lock_guard lock(impl_->mu);
  if (impl_->served.erase({job_id, version}) == 0)
    return not_found(describe(job_id, version) + " is not published by this process");
  return Status::success();
}

std::vector<std::pair<std::string, uint64_t>> CheckpointPublisher::published() const {
  std::lock_guard lock(impl_->mu);
  std::vector<std::pair<std::string, uint64_t>> out;
  for (const auto& [k, w] : impl_->served) out.push_back(k);
  return out;
}

CheckpointMessages make_checkpoint_messages(const std::string& job_id, uint64_t version, uint64_t learner_steps,
                                            uint64_t env_steps, std::span<const uint8_t> bytes,
                                            const std::string& origin, uint32_t chunk_bytes) {
  CheckpointMessages out;
  auto m = cut(job_id, version, learner_steps, env_steps, bytes, origin, chunk_bytes,
               [&](const CheckpointChunk& c, uint32_t) {
                 out.chunks.push_back(c);
                 return Status::success();
               });
  PIANOLA_CHECK(m.ok(), "make_checkpoint_messages: file too large for the checkpoints profile");
  out.manifest = std::move(m).value();
  return out;
}

// ---- listing and pulling ------------------------------------------------------------------------

namespace {

// Manifests seen by one subscription, newest sample per (job, version).
struct ManifestState {
  std::mutex mu;
  std::condition_variable cv;
  std::map<VersionKey, CheckpointManifest> seen;
  std::string job;  // the job being pulled ("" when listing)
  uint64_t job_arrivals = 0;
  std::chrono::steady_clock::time_point last_job_arrival{};
};

Result<Subscription> subscribe_manifests(Bus& bus, const std::shared_ptr<ManifestState>& st) {
  return bus.subscribe<CheckpointManifest>(topics::kCheckpointManifests, [st](const CheckpointManifest& m) {
    std::lock_guard lock(st->mu);
    st->seen[{m.job_id, m.version}] = m;
    if (m.job_id == st->job) {
      ++st->job_arrivals;
      st->last_job_arrival = std::chrono::steady_clock::now();
    }
    st->cv.notify_all();
  });
}

// "a (v1, v2); b (v7)" for the manifests seen.
std::string inventory(const std::map<VersionKey, CheckpointManifest>& seen) {
  std::string out;
  std::string job;
  for (const auto& [k, m] : seen) {
    if (k.first != job) {
      if (!job.empty()) out += "); ";
      job = k.first;
      out += "'" + job + "' (v" + std::to_string(k.second);
    } else {
      out += ", v" + std::to_string(k.second);
    }
  }
  if (!job.empty()) out += ")";
  return out;
}

// Chunks of one (job, version) being assembled.
struct ChunkState {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::vector<uint8_t>> data;  // by index
  std::vector<bool> good;                  // a copy matching its hash arrived
  std::map<uint32_t, std::string> bad;     // index -> what was wrong (no good copy yet)
  uint32_t num_good = 0;
  uint64_t strays = 0;  // chunks of this version whose index is past num_chunks

  bool settled() const { return num_good + bad.size() >= good.size(); }
};

}  // namespace

Result<std::vector<CheckpointManifest>> list_checkpoints(Bus& bus, std::chrono::milliseconds wait) {
  auto st = std::make_shared<ManifestState>();
  auto sub = subscribe_manifests(bus, st);
  if (!sub.ok()) return sub.status().with_context("listing checkpoints");
  // Transient-local history arrives once discovery has matched the writers: nothing says when all
  // of them have, so the caller's wait is the answer.
  std::this_thread::sleep_for(wait);
  std::lock_guard lock(st->mu);
  std::vector<CheckpointManifest> out;
  out.reserve(st->seen.size());
  for (const auto& [k, m] : st->seen) out.push_back(m);
  return out;
}

Result<std::vector<uint8_t>> pull_checkpoint(Bus& bus, const std::string& job_id, std::optional<uint64_t> version,
                                             std::chrono::milliseconds timeout, CheckpointManifest* manifest_out) {
  const auto start = std::chrono::steady_clock::now();
  const auto deadline = start + timeout;
  const std::string where =
      " on DDS domain " + std::to_string(bus.options().domain) + " (" + std::string(vendor_name(bus.vendor())) + ")";

  // 1. The manifest: exactly `version`, or the newest once the job's manifests stop arriving.
  CheckpointManifest m;
  {
    auto st = std::make_shared<ManifestState>();
    st->job = job_id;
    auto sub = subscribe_manifests(bus, st);
    if (!sub.ok()) return sub.status().with_context("pulling checkpoint '" + job_id + "'");
    std::unique_lock lock(st->mu);
    auto has_job = [&] {
      if (version) return st->seen.count({job_id, *version}) > 0;
      return st->job_arrivals > 0;
    };
    if (!st->cv.wait_until(lock, deadline, has_job)) {
      std::string what = version ? describe(job_id, *version) : "no checkpoint of job '" + job_id + "'";
      std::string msg = version ? "no " + what : what;
      msg += where + " within " + seconds(timeout) + "; ";
      std::string versions;
      for (const auto& [k, x] : st->seen)
        if (k.first == job_id) versions += (versions.empty() ? "v" : ", v") + std::to_string(k.second);
      if (!versions.empty())
        msg += "job '" + job_id + "' has " + versions;
      else if (!st->seen.empty())
        msg += "checkpoints seen: " + inventory(st->seen);
      else
        msg += "no checkpoints were seen at all: is a learner or `pianola ckpt serve` running on this domain?";
      return not_found(msg);
    }
    if (!version) {
      for (;;) {
        const uint64_t arrivals = st->job_arrivals;
        const auto until = std::min(st->last_job_arrival + kCheckpointSettle, deadline);
        if (!st->cv.wait_until(lock, until, [&] { return st->job_arrivals != arrivals; })) break;
      }
    }
    const uint64_t chosen =
        version ? *version
                : std::prev(st->seen.upper_bound({job_id, std::numeric_limits<uint64_t>::max()}))->first.second;
    m = st->seen.at({job_id, chosen});
  }
  const std::string what = describe(job_id, m.version);
  if (m.total_bytes == 0) return corrupt(what + ": its manifest says the file is empty");

  // 2. The chunks of that version, each checked against its hash as it arrives.
  auto cs = std::make_shared<ChunkState>();
  cs->data.resize(m.num_chunks);
  cs->good.assign(m.num_chunks, false);
  auto sub = bus.subscribe<CheckpointChunk>(topics::kCheckpointChunks, [cs, m](const CheckpointChunk& c) {
    // Chunks of other checkpoints arrive too (no content filter): skipped here, silently, rather than
    // by an accept predicate, which would log each one as a dropped sample.
    if (c.job_id != m.job_id || c.version != m.version) return;
    if (c.index >= m.num_chunks) {
      std::lock_guard lock(cs->mu);
      ++cs->strays;
      return;
    }
    std::string why;
    const uint64_t want = chunk_size(m.total_bytes, m.chunk_bytes, c.index);
    if (c.data.size() != want) {
      why = "has " + std::to_string(c.data.size()) + " bytes, its manifest says " + std::to_string(want);
    } else if (const std::string got = sha256_hex(c.data); got != m.chunk_sha256[c.index]) {
      why = "fails its SHA-256 check (manifest " + m.chunk_sha256[c.index].substr(0, 16) + "…, data " +
            got.substr(0, 16) + "…)";
    }
    std::lock_guard lock(cs->mu);
    if (cs->good[c.index]) return;
    if (why.empty()) {
      cs->good[c.index] = true;
      cs->data[c.index] = c.data;
      ++cs->num_good;
      cs->bad.erase(c.index);
    } else {
      cs->bad[c.index] = why;
    }
    cs->cv.notify_all();
  });
  if (!sub.ok()) return sub.status().with_context("pulling " + what);
  {
    std::unique_lock lock(cs->mu);
    if (!cs->cv.wait_until(lock, deadline, [&] { return cs->settled(); })) {
      const uint32_t missing = m.num_chunks - cs->num_good - static_cast<uint32_t>(cs->bad.size());
      std::string list;
      int listed = 0;
      for (uint32_t i = 0; i < m.num_chunks && listed < 8; ++i)
        if (!cs->good[i] && !cs->bad.count(i)) list += (listed++ ? ", " : "") + std::to_string(i);
      if (missing > 8) list += ", …";
      std::string msg =
          what + ": " + std::to_string(missing) + " of " + std::to_string(m.num_chunks) + " chunks missing after " +
          seconds(std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - start)) +
          " (index " + list + ")" + where + "; its publisher (" + m.origin +
          ") may have exited or withdrawn it — try again, or pull another version";
      if (!cs->bad.empty())
        msg += "; also chunk " + std::to_string(cs->bad.begin()->first) + " " + cs->bad.begin()->second;
      return timeout_error(msg);
    }
    if (!cs->bad.empty()) {
      const auto& [index, why] = *cs->bad.begin();
      const uint64_t first = static_cast<uint64_t>(index) * m.chunk_bytes;
      return corrupt(what + ": chunk " + std::to_string(index) + " of " + std::to_string(m.num_chunks) + " (bytes " +
                     std::to_string(first) + ".." +
                     std::to_string(first + chunk_size(m.total_bytes, m.chunk_bytes, index)) + ") " + why +
                     (cs->bad.size() > 1 ? " (" + std::to_string(cs->bad.size()) + " chunks bad)" : "") +
                     "; the publisher's copy (" + m.origin + ") is damaged: republish it or pull another version");
    }
  }
  sub = Subscription();  // stop receiving before assembling

  std::vector<uint8_t> out;
  out.reserve(m.total_bytes);
  for (auto& d : cs->data) {
    out.insert(out.end(), d.begin(), d.end());
    std::vector<uint8_t>().swap(d);
  }
  if (const std::string got = sha256_hex(out); got != m.sha256)
    return corrupt(what + ": every chunk matches its hash but the whole file does not (manifest " +
                   m.sha256.substr(0, 16) + "…, data " + got.substr(0, 16) +
                   "…): the manifest is inconsistent; republish the checkpoint");
  if (manifest_out != nullptr) *manifest_out = m;
  return out;
}

}  // namespace pianola
