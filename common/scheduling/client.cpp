#include "common/scheduling/client.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>

#include "common/checkpoint/archive.h"
#include "common/dds/topics.h"
#include "common/log.h"
#include "common/process.h"

namespace pianola::scheduler {
namespace {

using Clock = std::chrono::steady_clock;

std::chrono::milliseconds ms(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1000)); }

// Writes `request` until a reply with its request id arrives on `reply_topic`, re-sending every 2 s.
template <class Req, class Rep>
Result<Rep> request_reply(Bus& bus, std::string_view request_topic, std::string_view reply_topic, const Req& request,
                          double timeout_s) {
  if (!(timeout_s > 0 && timeout_s < 1e7)) return invalid_argument("the timeout must be a number of seconds > 0");
  std::mutex mu;
  std::condition_variable cv;
  std::optional<Rep> reply;
  SubscribeOptions<Rep> so;
  so.want = [&](const Rep& r) { return r.request_id == request.request_id; };
  auto sub = bus.subscribe<Rep>(
      reply_topic,
      [&](const Rep& r) {
        std::lock_guard lock(mu);
        if (!reply) reply = r;
        cv.notify_all();
      },
      so);
  if (!sub.ok()) return sub.status();
  auto pub = bus.publisher<Req>(request_topic);
  if (!pub.ok()) return pub.status();
  const auto deadline = Clock::now() + ms(timeout_s);
  if (!pub->wait_for_readers(1, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now())))
    return timeout_error("no scheduler on domain " + std::to_string(bus.options().domain) + " within " +
                         std::to_string(timeout_s) + " s (is `pianola scheduler` running?)");
  std::unique_lock lock(mu);
  while (!reply && Clock::now() < deadline) {
    lock.unlock();
    const Status st = pub->write(request);
    lock.lock();
    if (!st.ok()) log_line(LogLevel::kWarn, "client", "sending " + request.request_id + ": " + st.message());
    cv.wait_until(lock, std::min(deadline, Clock::now() + std::chrono::seconds(2)), [&] { return reply.has_value(); });
  }
  if (!reply)
    return timeout_error("no reply to request " + request.request_id + " within " + std::to_string(timeout_s) +
                         " s; it is safe to send it again");
  return std::move(*reply);
}

}  // namespace

Result<SubmissionReply> submit_queue(Bus& bus, const QueueSubmission& submission, double timeout_s) {
  return request_reply<QueueSubmission, SubmissionReply>(bus, topics::kSubmissions, topics::kSubmissionReplies,
                                                         submission, timeout_s);
}

Result<ControlReply> control_request(Bus& bus, const ControlRequest& request, double timeout_s) {
  return request_reply<ControlRequest, ControlReply>(bus, topics::kControlRequests, topics::kControlReplies, request,
                                                     timeout_s);
}

namespace {

// The status body as a document (nlohmann's ordered_json keeps the daemon's key order, so "the
// first" below means the first in the text); a body that is not JSON is a discarded value.
nlohmann::ordered_json parse_status(const std::string& body) {
  return nlohmann::ordered_json::parse(body, nullptr, /*allow_exceptions=*/false);
}

// Depth-first, in document order: the first member named `key` whose value is an unsigned number.
std::optional<uint64_t> first_unsigned(const nlohmann::ordered_json& j, const std::string& key) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (k == key && v.is_number_unsigned()) return v.get<uint64_t>();
      if (auto found = first_unsigned(v, key)) return found;
    }
  } else if (j.is_array()) {
    for (const auto& v : j)
      if (auto found = first_unsigned(v, key)) return found;
  }
  return std::nullopt;
}

}  // namespace

std::string status_text(const std::string& body) {
  const auto j = parse_status(body);
  if (!j.is_object()) return body;
  const auto it = j.find("text");
  return it != j.end() && it->is_string() ? it->get<std::string>() : body;
}

std::optional<uint64_t> status_number(const std::string& body, const std::string& key) {
  return first_unsigned(parse_status(body), key);
}

std::string random_request_id(const std::string& prefix) {
  std::random_device rd;
  char buf[40];
  std::snprintf(buf, sizeof buf, "-%08x%08x", rd(), rd());
  return prefix + buf;
}

Result<JobTargets> job_targets(const LeaseGrant& grant) {
  auto kv = parse_key_values(grant.config, "the config of job " + grant.job_id);
  if (!kv.ok()) return kv.status();
  JobTargets t;
  for (const auto& [k, v] : *kv) {
    char* end = nullptr;
    if (k == kJobTargetF1Key) {
      t.target_f1 = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end || !(t.target_f1 >= 0 && t.target_f1 <= 1))
        return invalid_argument("job " + grant.job_id + ": " + k + " = '" + v + "' is not an F1 in [0, 1]");
    } else if (k == kJobStepBudgetKey) {
      t.step_budget = std::strtoull(v.c_str(), &end, 10);
      if (end == v.c_str() || *end || t.step_budget == 0)
        return invalid_argument("job " + grant.job_id + ": " + k + " = '" + v + "' is not a step count > 0");
    } else if (k.rfind(kGrantDaggerPrefix, 0) != 0 && k.rfind(kGrantLearnerPrefix, 0) != 0) {
      return invalid_argument("job " + grant.job_id + ": unknown key '" + k + "' in its config (a newer scheduler?)");
    }
  }
  if (t.step_budget == 0)
    return invalid_argument("job " + grant.job_id + ": its config has no " + std::string(kJobStepBudgetKey));
  return t;
}

Result<std::map<std::string, std::string>> grant_overrides(const LeaseGrant& grant) {
  auto kv = parse_key_values(grant.config, "the config of job " + grant.job_id);
  if (!kv.ok()) return kv.status();
  std::map<std::string, std::string> out;
  for (auto& [k, v] : *kv)
    if (k.rfind(kGrantDaggerPrefix, 0) == 0 || k.rfind(kGrantLearnerPrefix, 0) == 0) out.emplace(k, std::move(v));
  return out;
}

Result<LeaseEndpoints> open_lease_endpoints(Bus& bus, const std::function<bool(const std::string&)>& mine,
                                            std::function<void(const LeaseGrant&)> on_grant,
                                            std::function<void(const LeaseRevocation&)> on_revocation) {
  LeaseEndpoints e;
  auto rq = bus.publisher<LeaseRequest>(topics::kLeaseRequests);
  if (!rq.ok()) return rq.status();
  e.requests = std::move(rq).value();
  auto hb = bus.publisher<Heartbeat>(topics::kHeartbeats);
  if (!hb.ok()) return hb.status();
  e.heartbeats = std::move(hb).value();
  auto rs = bus.publisher<JobResult>(topics::kJobResults);
  if (!rs.ok()) return rs.status();
  e.results = std::move(rs).value();
  SubscribeOptions<LeaseGrant> go;
  go.want = [mine](const LeaseGrant& g) { return mine(g.worker_id); };
  auto gs = bus.subscribe<LeaseGrant>(topics::kLeaseGrants, std::move(on_grant), go);
  if (!gs.ok()) return gs.status();
  e.grants = std::move(gs).value();
  SubscribeOptions<LeaseRevocation> ro;
  ro.want = [mine](const LeaseRevocation& r) { return mine(r.worker_id); };
  auto rv = bus.subscribe<LeaseRevocation>(topics::kLeaseRevocations, std::move(on_revocation), ro);
  if (!rv.ok()) return rv.status();
  e.revocations = std::move(rv).value();
  return e;
}

LeaseRequest make_lease_request(const std::string& worker_id, WorkerRole role, const std::vector<JobKind>& kinds,
                                const std::string& host, uint64_t seq) {
  LeaseRequest req;
  req.request_id = worker_id + "#" + std::to_string(seq);
  req.worker_id = worker_id;
  req.role = role;
  req.kinds = kinds;
  req.slots = 1;
  req.host = host;
  return req;
}

std::optional<uint64_t> lease_request_seq(const std::string& request_id) {
  const auto hash = request_id.rfind('#');
  if (hash == std::string::npos) return std::nullopt;
  uint64_t seq = 0;
  const char* end = request_id.data() + request_id.size();
  auto [p, ec] = std::from_chars(request_id.data() + hash + 1, end, seq);
  if (ec != std::errc() || p != end) return std::nullopt;
  return seq;
}

Heartbeat make_heartbeat(const std::string& worker_id, WorkerRole role, const std::string& host,
                         const LeaseProgress* lease) {
  Heartbeat hb;
  hb.worker_id = worker_id;
  hb.role = role;
  hb.host = host;
  hb.unix_s = unix_now();
  if (lease != nullptr) hb.leases.push_back(*lease);
  return hb;
}

JobResult make_job_result(const std::string& worker_id, const std::string& lease_id, const std::string& job_id,
                          JobOutcome outcome, const std::string& reason, float final_f1, uint64_t env_steps,
                          uint64_t checkpoint_version) {
  JobResult r;
  r.lease_id = lease_id;
  r.job_id = job_id;
  r.worker_id = worker_id;
  r.outcome = outcome;
  r.reason = reason;
  r.final_f1 = std::isfinite(final_f1) ? final_f1 : 0.0f;
  r.env_steps = env_steps;
  r.checkpoint_version = checkpoint_version;
  return r;
}

bool revokes(const LeaseRevocation& r, const std::string& lease_id, const std::string& job_id) {
  return r.lease_id == lease_id || (r.lease_id.empty() && r.job_id == job_id);
}

// ---- LeaseClient ---------------------------------------------------------------------------------

LeaseClient::LeaseClient(Bus& bus, LeaseClientOptions options) : bus_(bus), options_(std::move(options)) {}

Result<std::unique_ptr<LeaseClient>> LeaseClient::create(Bus& bus, const LeaseClientOptions& options) {
  if (options.worker_id.empty()) return invalid_argument("a lease client needs a worker id");
  if (!(options.request_every_s > 0)) return invalid_argument("request_every_s must be > 0");
  if (!(options.heartbeat_every_s >= 0)) return invalid_argument("heartbeat_every_s must be >= 0");
  std::unique_ptr<LeaseClient> c(new LeaseClient(bus, options));
  if (Status st = c->start(); !st.ok()) return st;
  return c;
}

Status LeaseClient::start() {
  auto e = open_lease_endpoints(
      bus_, [this](const std::string& worker_id) { return worker_id == options_.worker_id; },
      [this](const LeaseGrant& g) { on_grant(g); }, [this](const LeaseRevocation& r) { on_revocation(r); });
  if (!e.ok()) return e.status();
  lease_ = std::move(e).value();
  heartbeat_thread_ = std::thread([this] { heartbeat_loop(); });
  return Status::success();
}

LeaseClient::~LeaseClient() {
  lease_.grants = Subscription();
  lease_.revocations = Subscription();
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (heartbeat_thread_.joinable()) heartbeat_thread_.join();
}

void LeaseClient::on_grant(const LeaseGrant& g) {
  std::vector<LeaseGrant> give_back;
  {
    std::lock_guard lock(mu_);
    const bool known =
        (current_ && current_->lease_id == g.lease_id) ||
        std::any_of(pending_.begin(), pending_.end(), [&](const LeaseGrant& p) { return p.lease_id == g.lease_id; });
    if (known) return;  // a repeated grant (an answer to a repeated request)
    if (feeds_jobs(options_.role)) {
      // The newest assignment wins: an actor (or collector) feeds one job at a time.
      pending_.clear();
      pending_.push_back(g);
      if (current_) lost_ = true;
    } else if (current_ || !pending_.empty()) {
      give_back.push_back(g);
    } else {
      pending_.push_back(g);
    }
  }
  cv_.notify_all();
  for (const auto& extra : give_back) {
    log_line(LogLevel::kInfo, "lease", options_.worker_id + " gives back the extra lease " + extra.lease_id);
    (void)send_result(extra, JobOutcome::kReleased, std::string(kExtraGrantReason), 0, 0, 0);
  }
}

void LeaseClient::on_revocation(const LeaseRevocation& r) {
  {
    std::lock_guard lock(mu_);
    if (!current_ || !revokes(r, current_->lease_id, current_->job_id)) return;
    if (!lost_) log_line(LogLevel::kWarn, "lease", options_.worker_id + ": lost " + current_->job_id + ": " + r.reason);
    lost_ = true;
  }
  cv_.notify_all();
}

std::optional<LeaseGrant> LeaseClient::acquire(const std::function<bool()>& stop) {
  std::unique_lock lock(mu_);
  current_.reset();
  lost_ = false;
  progress_ = LeaseProgress{};
  auto next_request = Clock::now();
  while (!(stop && stop())) {
    if (!pending_.empty()) {
      current_ = std::move(pending_.front());
      pending_.pop_front();
      progress_.lease_id = current_->lease_id;
      progress_.job_id = current_->job_id;
      progress_.checkpoint_version = current_->resume_checkpoint_version;
      return current_;
    }
    if (Clock::now() >= next_request) {
      const LeaseRequest req =
          make_lease_request(options_.worker_id, options_.role, options_.kinds, options_.host, ++requests_sent_);
      lock.unlock();
      const Status st = lease_.requests.write(req);
      lock.lock();
      if (!st.ok()) log_line(LogLevel::kWarn, "lease", "asking for work: " + st.message());
      next_request = Clock::now() + ms(options_.request_every_s);
    }
    cv_.wait_until(lock, std::min(next_request, Clock::now() + std::chrono::milliseconds(200)));
  }
  return std::nullopt;
}

void LeaseClient::report(uint64_t env_steps, float best_f1, uint64_t checkpoint_version) {
  std::lock_guard lock(mu_);
  progress_.env_steps = env_steps;
  progress_.best_f1 = std::max(progress_.best_f1, std::isfinite(best_f1) ? best_f1 : 0.0f);
  progress_.checkpoint_version = std::max(progress_.checkpoint_version, checkpoint_version);
}

bool LeaseClient::lost() const {
  std::lock_guard lock(mu_);
  return lost_;
}

void LeaseClient::drop() {
  std::lock_guard lock(mu_);
  current_.reset();
  lost_ = false;
}

Status LeaseClient::send_result(const LeaseGrant& lease, JobOutcome outcome, const std::string& reason, float f1,
                                uint64_t env_steps, uint64_t checkpoint_version) {
  const JobResult r = make_job_result(options_.worker_id, lease.lease_id, lease.job_id, outcome, reason, f1, env_steps,
                                      checkpoint_version);
  if (!lease_.results.wait_for_readers(1, std::chrono::seconds(10)))
    log_line(LogLevel::kWarn, "lease",
             "no scheduler matched within 10 s; sending the result of " + lease.job_id +
                 " anyway (if it is lost, the lease expires and the job resumes from its checkpoint)");
  return lease_.results.write(r);
}

Status LeaseClient::finish(JobOutcome outcome, const std::string& reason, float final_f1, uint64_t env_steps,
                           uint64_t checkpoint_version) {
  std::optional<LeaseGrant> lease;
  LeaseProgress p;
  {
    std::lock_guard lock(mu_);
    lease.swap(current_);
    p = progress_;
    lost_ = false;
  }
  if (!lease) return invalid_argument("finish: no lease is held");
  if (feeds_jobs(options_.role)) return Status::success();
  return send_result(*lease, outcome, reason, std::max(final_f1, p.best_f1), std::max(env_steps, p.env_steps),
                     std::max(checkpoint_version, p.checkpoint_version));
}

void LeaseClient::heartbeat_loop() {
  std::unique_lock lock(mu_);
  while (!stopping_) {
    const bool held = current_ && !lost_;
    const Heartbeat hb = make_heartbeat(options_.worker_id, options_.role, options_.host, held ? &progress_ : nullptr);
    double period = options_.heartbeat_every_s > 0 ? options_.heartbeat_every_s : 2.0;
    if (held && options_.heartbeat_every_s <= 0 && current_->lease_timeout_s > 0)
      period = std::min(period, current_->lease_timeout_s / 3);
    lock.unlock();
    (void)lease_.heartbeats.write(hb);
    lock.lock();
    cv_.wait_for(lock, ms(period), [this] { return stopping_; });
  }
}

}  // namespace pianola::scheduler
