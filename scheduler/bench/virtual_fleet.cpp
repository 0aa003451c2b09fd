#include "scheduler/bench/virtual_fleet.h"

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <unistd.h>

#include "common/music/trajectory.h"
#include "common/process.h"

namespace pianola::scheduler_bench {
namespace {

unsigned long long ull(uint64_t v) { return static_cast<unsigned long long>(v); }

}  // namespace

VirtualFleet::VirtualFleet(Bus& bus, Options o) : bus_(bus), o_(std::move(o)), rng_(o_.seed * 1000003 + o_.first) {
  workers_.resize(o_.count);
  record_of_.resize(o_.count);
  for (uint32_t i = 0; i < o_.count; ++i) workers_[i].id = o_.tag + "/" + std::to_string(o_.first + i);
}

Status VirtualFleet::start(std::chrono::milliseconds match_timeout) {
  auto e = scheduler::open_lease_endpoints(
      bus_, [this](const std::string& worker_id) { return index_of(worker_id).has_value(); },
      [this](const LeaseGrant& g) { on_grant(g); }, [this](const LeaseRevocation& r) { on_revocation(r); });
  if (!e.ok()) return e.status();
  lease_ = std::move(e).value();
  if (!lease_.requests.wait_for_readers(1, match_timeout) || !lease_.results.wait_for_readers(1, match_timeout) ||
      !lease_.grants.wait_for_writers(1, match_timeout))
    return timeout_error("no scheduler matched on domain " + std::to_string(bus_.options().domain));
  // A fleet that starts over one request period, as real learners do: first requests and heartbeat
  // phases spread at random.
  const auto now = Clock::now();
  {
    std::lock_guard lock(mu_);
    std::uniform_real_distribution<double> u(0, 1);
    for (uint32_t i = 0; i < o_.count; ++i) {
      timers_.push({now + ms(u(rng_) * o_.request_every_s), i, Kind::kRequest, 0});
      timers_.push({now + ms(u(rng_) * o_.heartbeat_s), i, Kind::kHeartbeat, 0});
    }
  }
  thread_ = std::thread([this] { loop(); });
  return Status::success();
}

void VirtualFleet::stop() {
  lease_.grants = Subscription();
  lease_.revocations = Subscription();
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void VirtualFleet::print_records() const {
  for (const GrantRecord& r : records_)
    std::printf("grant %s %s %u %lld %lld %lld %d\n", r.job_id.c_str(), r.lease_id.c_str(), r.worker,
                static_cast<long long>(r.latency_us), static_cast<long long>(r.granted_ns),
                static_cast<long long>(r.done_ns), r.kept ? 1 : 0);
  std::printf(
      "summary requests=%llu heartbeats=%llu results=%llu releases=%llu revoked=%llu write_errors=%llu cpu_ms=%llu\n",
      ull(requests_sent_), ull(heartbeats_sent_), ull(results_sent_), ull(releases_sent_), ull(revoked_),
      ull(write_errors_), ull(static_cast<uint64_t>(process_cpu_s(getpid()) * 1000)));
}

void parse_fleet_output(const std::string& text, std::vector<GrantRecord>& records, FleetCounts& counts) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string what;
    l >> what;
    if (what == "grant") {
      GrantRecord g;
      int kept = 0;
      l >> g.job_id >> g.lease_id >> g.worker >> g.latency_us >> g.granted_ns >> g.done_ns >> kept;
      g.kept = kept != 0;
      if (l) records.push_back(std::move(g));
    } else if (what == "summary") {
      std::string kv;
      while (l >> kv) {
        const auto eq = kv.find('=');
        if (eq == std::string::npos) continue;
        const uint64_t v = std::strtoull(kv.c_str() + eq + 1, nullptr, 10);
        const std::string k = kv.substr(0, eq);
        if (k == "requests") counts.requests += v;
        if (k == "heartbeats") counts.heartbeats += v;
        if (k == "results") counts.results += v;
        if (k == "revoked") counts.revoked += v;
        if (k == "write_errors") counts.write_errors += v;
        if (k == "cpu_ms") counts.cpu_ms += v;
      }
    }
  }
}

// The local index of a worker id of this process, or nullopt.
std::optional<uint32_t> VirtualFleet::index_of(const std::string& worker_id) const {
  if (worker_id.size() <= o_.tag.size() + 1 || worker_id.compare(0, o_.tag.size(), o_.tag) != 0 ||
      worker_id[o_.tag.size()] != '/')
    return std::nullopt;
  uint32_t global = 0;
  const char* b = worker_id.data() + o_.tag.size() + 1;
  const char* e = worker_id.data() + worker_id.size();
  auto [p, ec] = std::from_chars(b, e, global);
  if (ec != std::errc() || p != e || global < o_.first || global - o_.first >= o_.count) return std::nullopt;
  return global - o_.first;
}

// A virtual learner's result: a success reports the clip's steps and an F1 of 0.9, as a learner
// that reached its target would; a release reports nothing, as LeaseClient's give-back does.
JobResult VirtualFleet::result(const Worker& w, JobOutcome outcome, const std::string& lease_id,
                               const std::string& job_id) const {
  const bool ok = outcome == JobOutcome::kSucceeded;
  return scheduler::make_job_result(
      w.id, lease_id, job_id, outcome,
      outcome == JobOutcome::kReleased ? std::string(scheduler::kExtraGrantReason) : std::string(), ok ? 0.9f : 0.0f,
      ok ? music::kClipSteps : 0, 0);
}

void VirtualFleet::on_grant(const LeaseGrant& g) {
  const auto now = Clock::now();
  const auto i = index_of(g.worker_id);
  {
    std::lock_guard lock(mu_);
    Worker& w = workers_[*i];
    if (w.lease_id == g.lease_id) return;  // a repeated grant
    GrantRecord rec{g.job_id, g.lease_id, o_.first + *i, -1, mono_ns(now), 0, true};
    const uint64_t seq = scheduler::lease_request_seq(g.request_id).value_or(0);
    for (const auto& [s, at] : w.asked)
      if (s == seq) rec.latency_us = std::chrono::duration_cast<std::chrono::microseconds>(now - at).count();
    if (!w.lease_id.empty()) {
      // Two of its requests were both answered: give the extra lease back, as LeaseClient does.
      rec.kept = false;
      rec.done_ns = rec.granted_ns;
      outbox_.emplace_back(result(w, JobOutcome::kReleased, g.lease_id, g.job_id));
      ++releases_sent_;
    } else {
      w.lease_id = g.lease_id;
      w.job_id = g.job_id;
      w.granted_at = now;
      w.asked.clear();
      ++w.epoch;
      std::uniform_real_distribution<double> work(0, 2 * o_.work_ms);
      timers_.push(
          {now + std::chrono::microseconds(static_cast<int64_t>(work(rng_) * 1000)), *i, Kind::kFinish, w.epoch});
      record_of_[*i] = records_.size();
    }
    records_.push_back(std::move(rec));
  }
  cv_.notify_one();
}

void VirtualFleet::on_revocation(const LeaseRevocation& r) {
  const auto i = index_of(r.worker_id);
  {
    std::lock_guard lock(mu_);
    Worker& w = workers_[*i];
    if (w.lease_id.empty() || !scheduler::revokes(r, w.lease_id, w.job_id)) return;
    ++revoked_;
    w.lease_id.clear();
    w.job_id.clear();
    ++w.epoch;
    timers_.push({Clock::now(), *i, Kind::kRequest, w.epoch});
  }
  cv_.notify_one();
}

// Under mu_: a LeaseRequest for worker i into the outbox, and a timer to ask again.
void VirtualFleet::ask(uint32_t i, Clock::time_point now) {
  Worker& w = workers_[i];
  LeaseRequest req = scheduler::make_lease_request(w.id, WorkerRole::kLearner, kinds_, "bench", ++w.requests);
  if (w.asked.size() >= 8) w.asked.erase(w.asked.begin());
  w.asked.emplace_back(w.requests, now);
  outbox_.emplace_back(std::move(req));
  ++requests_sent_;
  timers_.push({now + ms(o_.request_every_s), i, Kind::kRequest, w.epoch});
}

// Under mu_.
void VirtualFleet::fire(const Timer& t, Clock::time_point now) {
  Worker& w = workers_[t.worker];
  switch (t.kind) {
    case Kind::kRequest:
      if (t.epoch == w.epoch && w.lease_id.empty()) ask(t.worker, now);
      return;
    case Kind::kFinish:
      if (t.epoch != w.epoch || w.lease_id.empty()) return;
      outbox_.emplace_back(result(w, JobOutcome::kSucceeded, w.lease_id, w.job_id));
      ++results_sent_;
      records_[record_of_[t.worker]].done_ns = mono_ns(now);
      w.lease_id.clear();
      w.job_id.clear();
      ++w.epoch;
      ask(t.worker, now);
      return;
    case Kind::kHeartbeat: {
      // The lease's progress as a learner would report it: env steps growing with the time held.
      std::optional<LeaseProgress> held;
      if (!w.lease_id.empty()) {
        const double held_s = std::chrono::duration<double>(now - w.granted_at).count();
        held = LeaseProgress{w.lease_id, w.job_id, static_cast<uint64_t>(held_s * 1000), 0.5f, 0};
      }
      outbox_.emplace_back(scheduler::make_heartbeat(w.id, WorkerRole::kLearner, "bench", held ? &*held : nullptr));
      ++heartbeats_sent_;
      timers_.push({now + ms(o_.heartbeat_s), t.worker, Kind::kHeartbeat, 0});
      return;
    }
  }
}

void VirtualFleet::loop() {
  std::vector<Outgoing> out;
  std::unique_lock lock(mu_);
  while (!stopping_) {
    const auto now = Clock::now();
    while (!timers_.empty() && timers_.top().at <= now) {
      const Timer t = timers_.top();
      timers_.pop();
      fire(t, now);
    }
    if (!outbox_.empty()) {
      out.swap(outbox_);
      lock.unlock();  // writes may block (reliable topics): never under the lock the callbacks need
      for (const auto& m : out) {
        if (!std::visit([this](const auto& x) { return write(x); }, m).ok()) ++write_errors_;
      }
      out.clear();
      lock.lock();
      continue;
    }
    if (timers_.empty())
      cv_.wait(lock);
    else
      cv_.wait_until(lock, timers_.top().at);
  }
}

}  // namespace pianola::scheduler_bench
