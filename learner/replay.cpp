#include "learner/replay.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <span>
#include <string>
#include <sys/stat.h>

#include "common/checkpoint/archive.h"
#include "common/sha256.h"

namespace pianola::learner {
namespace {

// The file is the host's memory layout; pianola's hosts (x86-64, arm64) are little-endian.
static_assert(std::endian::native == std::endian::little, "replay files are little-endian");

constexpr char kMagic[8] = {'P', 'N', 'L', 'R', 'P', 'L', 'Y', '1'};
constexpr uint32_t kFormat = 1;
constexpr size_t kHashOffset = 72, kHeaderBytes = 104;  // the layout in replay.h
constexpr const char* kDamaged = "; the file is damaged or incomplete (a learner starts empty and replaces it)";

// Bytes of `size` transitions (replay.h): 2 state rows, an action row, reward and step, terminal.
uint64_t payload_bytes(int64_t size, uint64_t state_dim, uint64_t act_dim) {
  return static_cast<uint64_t>(size) * (4 * (2 * state_dim + act_dim + 2) + 1);
}

template <class T>
void put(uint8_t* at, T v) {
  std::memcpy(at, &v, sizeof v);
}

template <class T>
T get(const uint8_t* at) {
  T v;
  std::memcpy(&v, at, sizeof v);
  return v;
}

std::span<const uint8_t> bytes_of(const void* p, size_t n) { return {static_cast<const uint8_t*>(p), n}; }

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

bool all_finite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

std::string where(const Transition& t) {
  return "transition (job '" + t.job_id + "', actor '" + t.actor_id + "', episode " + std::to_string(t.episode) +
         ", step " + std::to_string(t.step) + ")";
}

}  // namespace

ReplayBuffer::ReplayBuffer(int64_t capacity, std::shared_ptr<const music::NoteTrajectory> trajectory, int state_dim,
                           int act_dim)
    : capacity_(capacity), trajectory_(std::move(trajectory)), state_dim_(state_dim), act_dim_(act_dim) {
  PIANOLA_CHECK(capacity_ >= 1, "replay capacity must be >= 1");
  PIANOLA_CHECK(trajectory_ != nullptr && trajectory_->num_steps() > 0, "replay needs a non-empty trajectory");
  PIANOLA_CHECK(state_dim_ > 0 && act_dim_ > 0, "replay needs positive state and action sizes");
  const auto cap = static_cast<size_t>(capacity_);
  states_.reserve(cap * static_cast<size_t>(state_dim_));
  next_states_.reserve(cap * static_cast<size_t>(state_dim_));
  actions_.reserve(cap * static_cast<size_t>(act_dim_));
  rewards_.reserve(cap);
  steps_.reserve(cap);
  terminal_.reserve(cap);

  const int n = trajectory_->num_steps();
  goal_rows_.assign(static_cast<size_t>(n + music::kLookahead) * music::kGoalRowDim, 0.0f);
  for (int t = 0; t < n; ++t) {
    const music::GoalStep& g = trajectory_->step(t);
    float* r = goal_rows_.data() + static_cast<size_t>(t) * music::kGoalRowDim;
    for (int k = 0; k < music::kNumKeys; ++k) r[k] = g.keys[static_cast<size_t>(k)] ? 1.0f : 0.0f;
    r[music::kNumKeys] = g.sustain ? 1.0f : 0.0f;
  }
}

Status ReplayBuffer::add(const Transition& t) {
  auto size_error = [&](const char* what, size_t got, int want) {
    return invalid_argument(where(t) + ": " + what + " has " + std::to_string(got) + " floats, expected " +
                            std::to_string(want));
  };
  if (t.state.size() != static_cast<size_t>(state_dim_)) return size_error("state", t.state.size(), state_dim_);
  if (t.next_state.size() != static_cast<size_t>(state_dim_))
    return size_error("next_state", t.next_state.size(), state_dim_);
  if (t.action.size() != static_cast<size_t>(act_dim_)) return size_error("action", t.action.size(), act_dim_);
  if (t.step >= static_cast<uint32_t>(trajectory_->num_steps()))
    return invalid_argument(where(t) + ": step " + std::to_string(t.step) + " is past the clip's " +
                            std::to_string(trajectory_->num_steps()) + " steps (another clip or song?)");
  if (!all_finite(t.state)) return invalid_argument(where(t) + ": state has a non-finite value");
  if (!all_finite(t.next_state)) return invalid_argument(where(t) + ": next_state has a non-finite value");
  if (!all_finite(t.action)) return invalid_argument(where(t) + ": action has a non-finite value");
  if (!std::isfinite(t.reward)) return invalid_argument(where(t) + ": reward is not finite");

  std::lock_guard<std::mutex> lock(mu_);
  const auto sd = static_cast<size_t>(state_dim_), ad = static_cast<size_t>(act_dim_);
  if (size_ < capacity_) {
    states_.insert(states_.end(), t.state.begin(), t.state.end());
    next_states_.insert(next_states_.end(), t.next_state.begin(), t.next_state.end());
    actions_.insert(actions_.end(), t.action.begin(), t.action.end());
    rewards_.push_back(t.reward);
    steps_.push_back(t.step);
    terminal_.push_back(t.terminal ? 1 : 0);
    ++size_;
  } else {
    const auto i = static_cast<size_t>(next_);
    std::copy(t.state.begin(), t.state.end(), states_.begin() + static_cast<std::ptrdiff_t>(i * sd));
    std::copy(t.next_state.begin(), t.next_state.end(), next_states_.begin() + static_cast<std::ptrdiff_t>(i * sd));
    std::copy(t.action.begin(), t.action.end(), actions_.begin() + static_cast<std::ptrdiff_t>(i * ad));
    rewards_[i] = t.reward;
    steps_[i] = t.step;
    terminal_[i] = t.terminal ? 1 : 0;
  }
  next_ = (next_ + 1) % capacity_;
  ++added_;
  return {};
}

int64_t ReplayBuffer::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return size_;
}

int64_t ReplayBuffer::total_added() const {
  std::lock_guard<std::mutex> lock(mu_);
  return added_;
}

uint64_t ReplayBuffer::clip_fingerprint() const {
  Sha256 sha;
  sha.update(bytes_of(goal_rows_.data(), goal_rows_.size() * sizeof(float)));
  return get<uint64_t>(sha.finish().data());
}

Status ReplayBuffer::save(const std::string& path) const {
  const auto sd = static_cast<uint64_t>(state_dim_), ad = static_cast<uint64_t>(act_dim_);
  const uint64_t fingerprint = clip_fingerprint();
  // The bytes are allocated and their pages touched before the lock, for the transitions there are
  // now and a margin for those that come before it is taken; under it, only the copies (the size
  // only grows, and beyond the margin the vector grows there).
  std::vector<uint8_t> bytes(kHeaderBytes + payload_bytes(std::min(capacity_, size() + 4096), sd, ad));
  {
    std::lock_guard<std::mutex> lock(mu_);
    bytes.resize(kHeaderBytes + payload_bytes(size_, sd, ad));
    uint8_t* h = bytes.data();
    std::memcpy(h, kMagic, sizeof kMagic);
    put<uint32_t>(h + 8, kFormat);
    put<uint32_t>(h + 12, static_cast<uint32_t>(state_dim_));
    put<uint32_t>(h + 16, static_cast<uint32_t>(act_dim_));
    put<uint32_t>(h + 20, static_cast<uint32_t>(trajectory_->num_steps()));
    put<int64_t>(h + 24, capacity_);
    put<int64_t>(h + 32, size_);
    put<int64_t>(h + 40, next_);
    put<int64_t>(h + 48, added_);
    put<uint64_t>(h + 56, fingerprint);
    put<uint64_t>(h + 64, bytes.size() - kHeaderBytes);
    uint8_t* p = h + kHeaderBytes;
    auto append = [&p](const auto& v) {
      const size_t n = v.size() * sizeof(v[0]);
      if (n > 0) std::memcpy(p, v.data(), n);
      p += n;
    };
    append(states_);
    append(next_states_);
    append(actions_);
    append(rewards_);
    append(steps_);
    append(terminal_);
    PIANOLA_CHECK(p == bytes.data() + bytes.size(), "replay arrays out of step with size");
  }
  Sha256 sha;
  sha.update(std::span<const uint8_t>(bytes).first(kHashOffset));
  sha.update(std::span<const uint8_t>(bytes).subspan(kHeaderBytes));
  const auto digest = sha.finish();
  std::memcpy(bytes.data() + kHashOffset, digest.data(), digest.size());
  return write_file_atomic(path, bytes);
}

Status ReplayBuffer::load(const std::string& path) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rbe"));
  if (!f) {
    const int err = errno;
    if (err == ENOENT) return not_found("replay file " + path + " does not exist");
    return internal_error("cannot open replay file " + path + ": " + std::strerror(err));
  }
  struct stat st {};
  if (::fstat(::fileno(f.get()), &st) != 0) return internal_error("cannot stat " + path + ": " + std::strerror(errno));
  const auto file_size = static_cast<uint64_t>(st.st_size);
  auto damaged = [&](const std::string& what) { return corrupt(path + ": " + what + kDamaged); };
  if (file_size < kHeaderBytes)
    return damaged("truncated at byte " + std::to_string(file_size) + " (the header needs " +
                   std::to_string(kHeaderBytes) + " bytes)");
  std::array<uint8_t, kHeaderBytes> h{};
  if (std::fread(h.data(), 1, h.size(), f.get()) != h.size()) return damaged("cannot read the header");
  if (std::memcmp(h.data(), kMagic, sizeof kMagic) != 0)
    return corrupt(path + ": not a pianola replay file (bad magic at byte 0)");
  if (const auto format = get<uint32_t>(h.data() + 8); format != kFormat)
    return corrupt(path + ": replay format " + std::to_string(format) + " at byte 8; this build reads format " +
                   std::to_string(kFormat) + " (a learner starts empty and replaces it)");

  // Another job's shape: refused before the payload is read.
  const auto sd = get<uint32_t>(h.data() + 12), ad = get<uint32_t>(h.data() + 16);
  const auto clip_steps = get<uint32_t>(h.data() + 20);
  const auto capacity = get<int64_t>(h.data() + 24);
  auto mismatch = [&](const std::string& what) {
    return invalid_argument(path + ": " + what + " (a replay of another job's transitions)");
  };
  if (sd != static_cast<uint32_t>(state_dim_) || ad != static_cast<uint32_t>(act_dim_))
    return mismatch("state_dim " + std::to_string(sd) + " and act_dim " + std::to_string(ad) +
                    " (bytes 12, 16), the buffer's are " + std::to_string(state_dim_) + " and " +
                    std::to_string(act_dim_));
  if (capacity != capacity_)
    return mismatch("capacity " + std::to_string(capacity) + " (byte 24), the buffer's is " +
                    std::to_string(capacity_) + " (droq.replay_capacity changed?)");
  if (clip_steps != static_cast<uint32_t>(trajectory_->num_steps()) ||
      get<uint64_t>(h.data() + 56) != clip_fingerprint())
    return mismatch("recorded on a clip of " + std::to_string(clip_steps) +
                    " steps with other notes (bytes 20, 56), this clip has " +
                    std::to_string(trajectory_->num_steps()) + " steps");

  // The counters must be those of a ring that took total_added transitions.
  const auto size = get<int64_t>(h.data() + 32), next = get<int64_t>(h.data() + 40);
  const auto added = get<int64_t>(h.data() + 48);
  if (added < 0 || size != std::min(added, capacity) || next != added % capacity)
    return damaged("size " + std::to_string(size) + ", next " + std::to_string(next) + " and total_added " +
                   std::to_string(added) + " (bytes 32-55) do not fit a ring of capacity " + std::to_string(capacity));
  const uint64_t payload = payload_bytes(size, sd, ad);
  if (const auto field = get<uint64_t>(h.data() + 64); field != payload)
    return damaged("payload bytes " + std::to_string(field) + " at byte 64, " + std::to_string(size) +
                   " transitions take " + std::to_string(payload));
  if (file_size < kHeaderBytes + payload)
    return damaged("truncated at byte " + std::to_string(file_size) + " (" + std::to_string(size) +
                   " transitions end at byte " + std::to_string(kHeaderBytes + payload) + ")");
  if (file_size > kHeaderBytes + payload)
    return damaged(std::to_string(file_size - kHeaderBytes - payload) + " trailing bytes after byte " +
                   std::to_string(kHeaderBytes + payload));

  // The arrays, read straight into vectors reserved to the capacity (adds after a load do not
  // reallocate), hashed as they come.
  const auto n = static_cast<size_t>(size), cap = static_cast<size_t>(capacity_);
  std::vector<float> states, next_states, actions, rewards;
  std::vector<uint32_t> steps;
  std::vector<uint8_t> terminal;
  Sha256 sha;
  sha.update(std::span<const uint8_t>(h).first(kHashOffset));
  uint64_t offset = kHeaderBytes;
  auto read = [&](auto& v, size_t row, size_t rows, const char* what) -> Status {
    v.reserve(cap * row);
    v.resize(rows * row);
    const size_t bytes = v.size() * sizeof(v[0]);
    if (bytes > 0 && std::fread(v.data(), 1, bytes, f.get()) != bytes)
      return damaged(std::string("cannot read the ") + what + " at byte " + std::to_string(offset) +
                     (std::ferror(f.get()) ? std::string(": ") + std::strerror(errno) : " (the file shrank)"));
    sha.update(bytes_of(v.data(), bytes));
    offset += bytes;
    return Status::success();
  };
  PIANOLA_RETURN_IF_ERROR(read(states, sd, n, "states"));
  PIANOLA_RETURN_IF_ERROR(read(next_states, sd, n, "next states"));
  PIANOLA_RETURN_IF_ERROR(read(actions, ad, n, "actions"));
  PIANOLA_RETURN_IF_ERROR(read(rewards, 1, n, "rewards"));
  PIANOLA_RETURN_IF_ERROR(read(steps, 1, n, "steps"));
  PIANOLA_RETURN_IF_ERROR(read(terminal, 1, n, "terminal flags"));
  if (sha.finish() != get<std::array<uint8_t, 32>>(h.data() + kHashOffset))
    return damaged("does not match its SHA-256 (bytes 72-103)");
  const uint64_t steps_at = kHeaderBytes + payload_bytes(size, sd, ad) - 5 * n;
  for (size_t i = 0; i < n; ++i) {
    if (steps[i] >= clip_steps)
      return damaged("slot " + std::to_string(i) + " has step " + std::to_string(steps[i]) + " (byte " +
                     std::to_string(steps_at + 4 * i) + "), past the clip's " + std::to_string(clip_steps) + " steps");
    if (terminal[i] > 1)
      return damaged("slot " + std::to_string(i) + " has terminal flag " + std::to_string(terminal[i]) + " (byte " +
                     std::to_string(steps_at + 4 * n + i) + "), not 0 or 1");
  }

  std::lock_guard<std::mutex> lock(mu_);
  states_.swap(states);
  next_states_.swap(next_states);
  actions_.swap(actions);
  rewards_.swap(rewards);
  steps_.swap(steps);
  terminal_.swap(terminal);
  size_ = size;
  next_ = next;
  added_ = added;
  return Status::success();
}

void ReplayBuffer::sample(int batch_size, std::mt19937_64& rng, Batch& out) const {
  PIANOLA_CHECK(batch_size > 0, "sample of an empty batch");
  const int od = obs_dim();
  const auto bs = static_cast<size_t>(batch_size), sd = static_cast<size_t>(state_dim_),
             ad = static_cast<size_t>(act_dim_), odz = static_cast<size_t>(od);
  out.size = batch_size;
  out.obs_dim = od;
  out.act_dim = act_dim_;
  out.obs.resize(bs * odz);
  out.next_obs.resize(bs * odz);
  out.action.resize(bs * ad);
  out.reward.resize(bs);
  out.not_done.resize(bs);

  const int n = trajectory_->num_steps();
  auto window = [&](int t) {
    return goal_rows_.data() + static_cast<size_t>(music::observation_goal_step(t, n)) * music::kGoalRowDim;
  };
  std::lock_guard<std::mutex> lock(mu_);
  PIANOLA_CHECK(size_ > 0, "sample from an empty replay buffer");
  std::uniform_int_distribution<int64_t> pick(0, size_ - 1);
  for (size_t b = 0; b < bs; ++b) {
    const auto i = static_cast<size_t>(pick(rng));
    const int step = static_cast<int>(steps_[i]);
    float* o = out.obs.data() + b * odz;
    float* no = out.next_obs.data() + b * odz;
    std::memcpy(o, window(step), sizeof(float) * music::kGoalDim);
    std::memcpy(o + music::kGoalDim, states_.data() + i * sd, sizeof(float) * sd);
    std::memcpy(no, window(step + 1), sizeof(float) * music::kGoalDim);
    std::memcpy(no + music::kGoalDim, next_states_.data() + i * sd, sizeof(float) * sd);
    std::memcpy(out.action.data() + b * ad, actions_.data() + i * ad, sizeof(float) * ad);
    out.reward[b] = rewards_[i];
    out.not_done[b] = terminal_[i] ? 0.0f : 1.0f;
  }
}

}  // namespace pianola::learner
