#include "scheduler/daemon.h"

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>
#include <thread>
#include <variant>

#include "common/hash.h"
#include "common/json.h"
#include "common/log.h"
#include "common/process.h"
#include "common/topics.h"

namespace pianola::scheduler {
namespace {

constexpr const char* kLog = "scheduler";

const char* kind_name(JobKind k) {
  switch (k) {
    case JobKind::kSpecialist:
      return "specialist";
    case JobKind::kDagger:
      return "dagger";
    case JobKind::kEval:
      return "eval";
  }
  return "unknown";
}

using Request = std::variant<QueueSubmission, ControlRequest, LeaseRequest, Heartbeat, JobResult>;

// The daemon's state: the request queue (filled by DDS callbacks) and the worker that drains it.
class Daemon {
 public:
  Daemon(Bus& bus, const SchedulerOptions& options, std::unique_ptr<Store> store)
      : bus_(bus), options_(options), store_(std::move(store)) {}

  Status start() {
    auto sr = bus_.publisher<SubmissionReply>(topics::kSubmissionReplies);
    if (!sr.ok()) return sr.status();
    submission_replies_ = std::move(sr).value();
    auto cr = bus_.publisher<ControlReply>(topics::kControlReplies);
    if (!cr.ok()) return cr.status();
    control_replies_ = std::move(cr).value();
    auto lg = bus_.publisher<LeaseGrant>(topics::kLeaseGrants);
    if (!lg.ok()) return lg.status();
    grants_ = std::move(lg).value();
    worker_ = std::thread([this] { work(); });
    // Subscriptions last (dependency order): callbacks may fire as soon as they exist.
    if (Status st = add<QueueSubmission>(topics::kSubmissions, subs_[0]); !st.ok()) return st;
    if (Status st = add<ControlRequest>(topics::kControlRequests, subs_[1]); !st.ok()) return st;
    if (Status st = add<LeaseRequest>(topics::kLeaseRequests, subs_[2]); !st.ok()) return st;
    if (Status st = add<Heartbeat>(topics::kHeartbeats, subs_[3]); !st.ok()) return st;
    return add<JobResult>(topics::kJobResults, subs_[4]);
  }

  // Reverse teardown: subscriptions first (no more callbacks), then the worker, then publishers.
  void stop() {
    for (auto& s : subs_) s = Subscription();
    {
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (worker_.joinable()) worker_.join();
    log_line(LogLevel::kInfo, kLog,
             "stopped: " + std::to_string(handled_) + " requests handled, " + std::to_string(errors_) + " refused");
  }

 private:
  template <class T>
  Status add(std::string_view topic, Subscription& out) {
    auto sub = bus_.subscribe<T>(topic, [this](const T& sample) {
      {
        std::lock_guard lock(mu_);
        queue_.emplace_back(sample);
      }
      cv_.notify_one();
    });
    if (!sub.ok()) return sub.status();
    out = std::move(sub).value();
    return Status::success();
  }

  void work() {
    auto next_expiry = std::chrono::steady_clock::now();
    const auto every = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(options_.expire_every_s));
    for (;;) {
      std::optional<Request> req;
      {
        std::unique_lock lock(mu_);
        cv_.wait_until(lock, next_expiry, [&] { return stopping_ || !queue_.empty(); });
        if (stopping_) return;
        if (!queue_.empty()) {
          req = std::move(queue_.front());
          queue_.pop_front();
        }
      }
      if (req) {
        ++handled_;
        std::visit([this](auto& r) { handle(r); }, *req);
      }
      if (std::chrono::steady_clock::now() >= next_expiry) {
        auto n = store_->expire(unix_now());
        if (!n.ok())
          refuse("expiry sweep: " + n.status().message());
        else if (*n > 0)
          log_line(LogLevel::kInfo, kLog, std::to_string(*n) + " expired lease(s) put back in the queue");
        next_expiry = std::chrono::steady_clock::now() + every;
      }
    }
  }

  void refuse(const std::string& why) {
    ++errors_;
    limiter_.log(LogLevel::kWarn, kLog, why);
  }

  void reply(const SubmissionReply& r) {
    if (Status st = submission_replies_.write(r); !st.ok()) refuse("writing a submission reply: " + st.message());
  }
  void reply(const ControlReply& r) {
    if (Status st = control_replies_.write(r); !st.ok()) refuse("writing a control reply: " + st.message());
  }

  void handle(const QueueSubmission& s) {
    SubmissionReply r;
    r.request_id = s.request_id;
    auto res = store_->submit(s, unix_now());
    if (!res.ok()) {
      r.error = res.status().message();
      refuse("submission " + s.request_id + " from " + s.client + " refused: " + r.error);
    } else {
      r.queue_id = res->queue_id;
      r.songs_accepted = res->songs_accepted;
      r.jobs_created = res->duplicate ? 0 : res->jobs_created;
      r.rejected = res->rejected;
      log_line(LogLevel::kInfo, kLog,
               std::string(res->duplicate ? "repeated submission " : "submission ") + s.request_id + " -> queue " +
                   r.queue_id + " (" + std::to_string(r.songs_accepted) + " songs, " +
                   std::to_string(res->jobs_created) + " jobs)");
    }
    reply(r);
  }

  void handle(const ControlRequest& c) {
    ControlReply r;
    r.request_id = c.request_id;
    Status st;
    if (c.verb == "status") {
      auto body = status_json(*store_, c.target);
      if (body.ok())
        r.body_json = std::move(body).value();
      else
        st = body.status();
    } else if (c.verb == "cancel" || c.verb == "retry") {
      if (c.target.empty())
        st = invalid_argument(c.verb + " needs a queue or job id");
      else
        st = c.verb == "cancel" ? store_->cancel(c.target) : store_->retry(c.target);
      if (st.ok()) {
        r.body_json = "{\"verb\":" + json_quote(c.verb) + ",\"target\":" + json_quote(c.target) + "}";
        log_line(LogLevel::kInfo, kLog, c.verb + " " + c.target + " (from " + c.client + ")");
      }
    } else {
      st = invalid_argument("unknown verb '" + c.verb + "' (the scheduler knows status, cancel and retry)");
    }
    r.ok = st.ok();
    if (!st.ok()) {
      r.error = st.message();
      refuse("control request " + c.request_id + " (" + c.verb + "): " + r.error);
    }
    reply(r);
  }

  void handle(const LeaseRequest& l) {
    for (uint32_t i = 0; i < l.slots; ++i) {
      auto g = store_->grant(l.worker_id, l.kinds, unix_now(), options_.lease_s);
      if (!g.ok()) {
        refuse("lease request " + l.request_id + " from " + l.worker_id + ": " + g.status().message());
        return;
      }
      if (!g->has_value()) return;  // nothing runnable
      const JobRecord& job = **g;
      auto song = store_->song(job.queue_id, job.song_id);
      if (!song.ok()) {
        // The job cannot be described; give it back so that it is not held by nobody until expiry.
        (void)store_->finish(job.lease_id, JobOutcome::kFailed, "scheduler: " + song.status().message());
        refuse("grant of " + job.job_id + ": " + song.status().message());
        continue;
      }
      LeaseGrant grant;
      grant.request_id = l.request_id;
      grant.worker_id = l.worker_id;
      grant.lease_id = job.lease_id;
      grant.job_id = job.job_id;
      grant.kind = job.kind;
      grant.role = l.role;
      grant.song_spec = std::move(song).value();
      grant.clip_spec = Clip{job.song_id, job.clip_index, job.clip_start_step, job.clip_num_steps};
      grant.seed = job_seed(job.job_id);
      grant.resume_checkpoint_version = job.checkpoint_version;
      grant.lease_timeout_s = options_.lease_s;
      log_line(LogLevel::kInfo, kLog, "granted " + job.job_id + " to " + l.worker_id + " (lease " + job.lease_id + ")");
      if (Status st = grants_.write(grant); !st.ok()) refuse("writing a lease grant: " + st.message());
    }
  }

  void handle(const Heartbeat& h) {
    for (const auto& id : h.lease_ids)
      if (Status st = store_->renew(id, unix_now(), options_.lease_s); !st.ok())
        refuse("heartbeat from " + h.worker_id + ": " + st.message());
  }

  void handle(const JobResult& j) {
    if (Status st = store_->progress(j.lease_id, j.env_steps, j.final_f1, j.checkpoint_version); !st.ok()) {
      refuse("result for " + j.job_id + " from " + j.worker_id + ": " + st.message());
      return;
    }
    if (Status st = store_->finish(j.lease_id, j.outcome, j.reason); !st.ok())
      refuse("result for " + j.job_id + " from " + j.worker_id + ": " + st.message());
    else
      log_line(LogLevel::kInfo, kLog,
               "job " + j.job_id + " finished (" + std::to_string(static_cast<int>(j.outcome)) + ")");
  }

  Bus& bus_;
  const SchedulerOptions options_;
  std::unique_ptr<Store> store_;  // used by the worker thread only
  Publisher<SubmissionReply> submission_replies_;
  Publisher<ControlReply> control_replies_;
  Publisher<LeaseGrant> grants_;
  Subscription subs_[5];
  std::thread worker_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Request> queue_;          // guarded by mu_
  bool stopping_ = false;              // guarded by mu_
  uint64_t handled_ = 0, errors_ = 0;  // worker thread (read after join)
  LogRateLimiter limiter_{20};
};

}  // namespace

uint64_t job_seed(const std::string& job_id) { return fnv1a64(job_id); }

Result<std::string> status_json(Store& store, const std::string& queue_id) {
  auto counts = store.queue_counts();
  if (!counts.ok()) return counts.status();
  std::vector<QueueCounts> queues;
  for (const auto& q : *counts)
    if (queue_id.empty() || q.queue_id == queue_id) queues.push_back(q);
  if (!queue_id.empty() && queues.empty()) return not_found("no queue '" + queue_id + "' in " + store.path());
  auto jobs = store.jobs(queue_id);
  if (!jobs.ok()) return jobs.status();

  std::string out = "{\"queues\":[";
  std::string text;
  char line[512];
  std::snprintf(line, sizeof line, "%-20s %8s %7s %7s %9s %7s %9s\n", "QUEUE", "PRIORITY", "QUEUED", "LEASED",
                "SUCCEEDED", "FAILED", "CANCELLED");
  text += line;
  for (size_t i = 0; i < queues.size(); ++i) {
    const auto& q = queues[i];
    out += (i ? "," : "") + std::string("{\"queue_id\":") + json_quote(q.queue_id) +
           ",\"request_id\":" + json_quote(q.request_id) + ",\"client\":" + json_quote(q.client) +
           ",\"priority\":" + std::to_string(q.priority) + ",\"counts\":{\"queued\":" + std::to_string(q.queued) +
           ",\"leased\":" + std::to_string(q.leased) + ",\"succeeded\":" + std::to_string(q.succeeded) +
           ",\"failed\":" + std::to_string(q.failed) + ",\"cancelled\":" + std::to_string(q.cancelled) + "}}";
    std::snprintf(line, sizeof line, "%-20s %8d %7u %7u %9u %7u %9u\n", q.queue_id.c_str(), q.priority, q.queued,
                  q.leased, q.succeeded, q.failed, q.cancelled);
    text += line;
  }
  out += "],\"jobs\":[";
  std::snprintf(line, sizeof line, "\n%-24s %-10s %-9s %8s %6s %6s %10s  %s\n", "JOB", "KIND", "STATE", "ATTEMPTS",
                "CKPT", "F1", "ENV_STEPS", "WORKER / LAST ERROR");
  text += line;
  for (size_t i = 0; i < jobs->size(); ++i) {
    const auto& j = (*jobs)[i];
    out += (i ? "," : "") + std::string("{\"job_id\":") + json_quote(j.job_id) +
           ",\"queue_id\":" + json_quote(j.queue_id) + ",\"kind\":" + json_quote(kind_name(j.kind)) +
           ",\"state\":" + json_quote(j.state) + ",\"song_id\":" + json_quote(j.song_id) +
           ",\"clip_index\":" + std::to_string(j.clip_index) + ",\"attempts\":" + std::to_string(j.attempts) +
           ",\"checkpoint_version\":" + std::to_string(j.checkpoint_version) +
           ",\"best_f1\":" + std::to_string(j.best_f1) + ",\"env_steps\":" + std::to_string(j.env_steps) +
           ",\"worker\":" + json_quote(j.worker_id) + ",\"last_error\":" + json_quote(j.last_error) + "}";
    const std::string who = j.worker_id.empty() ? j.last_error : j.worker_id;
    std::snprintf(line, sizeof line, "%-24s %-10s %-9s %8u %6llu %6.3f %10llu  %s\n", j.job_id.c_str(),
                  kind_name(j.kind), j.state.c_str(), j.attempts, static_cast<unsigned long long>(j.checkpoint_version),
                  static_cast<double>(j.best_f1), static_cast<unsigned long long>(j.env_steps), who.c_str());
    text += line;
  }
  out += "],\"text\":" + json_quote(text) + "}";
  return out;
}

Status run_scheduler(Bus& bus, const SchedulerOptions& options, ShutdownSignal& shutdown) {
  if (options.db_path.empty()) return invalid_argument("the scheduler needs a database path (--db PATH)");
  if (!(options.lease_s > 0)) return invalid_argument("the lease timeout must be > 0 s");
  if (!(options.expire_every_s > 0)) return invalid_argument("the expiry interval must be > 0 s");
  auto store = Store::open(options.db_path, options.store);
  if (!store.ok()) return store.status();
  Daemon daemon(bus, options, std::move(store).value());
  if (Status st = daemon.start(); !st.ok()) {
    daemon.stop();
    return st;
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s serving %s on domain %u (lease %.1f s)", options.scheduler_id.c_str(),
                options.db_path.c_str(), bus.options().domain, options.lease_s);
  log_line(LogLevel::kInfo, kLog, buf);
  while (!shutdown.wait_for(std::chrono::hours(1))) {
  }
  daemon.stop();
  return Status::success();
}

}  // namespace pianola::scheduler
