#include "scheduler/daemon.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <type_traits>
#include <variant>

#include "common/checkpoint/archive.h"
#include "common/dds/topics.h"
#include "common/hash.h"
#include "common/json.h"
#include "common/log.h"
#include "common/process.h"

namespace pianola::scheduler {
namespace {

constexpr const char* kLog = "scheduler";

using Request = std::variant<PreparedSubmission, ControlRequest, LeaseRequest, Heartbeat, JobResult>;
using Outgoing = std::variant<SubmissionReply, ControlReply, LeaseGrant, LeaseRevocation>;

// An actor's (or collector's) assignment: which running job it feeds. They are stateless, so
// assignments live in memory only; after a restart they are rebuilt from their heartbeats.
struct ActorSlot {
  WorkerRole role = WorkerRole::kActor;  // kActor (specialist jobs) or kCollector (dagger jobs)
  std::string job_id;
  std::string lease_id;
  double expires_unix_s = 0;
  uint64_t assigned_seq = 0;  // order of assignment: rebalancing moves the newest first
};

// The daemon's state: the request queue (filled by DDS callbacks) and the worker that drains it.
class Daemon {
 public:
  Daemon(Bus& bus, const SchedulerOptions& options, std::unique_ptr<Store> store)
      : bus_(bus), options_(options), store_(std::move(store)) {}

  Status start() {
    // Leases held when the previous scheduler stopped get one lease period from now to heartbeat
    // again: workers that kept running while it was down are not expired (and their jobs not run
    // twice) just because nobody was there to renew them.
    // A submission that was being stored in parts when the previous scheduler stopped was never
    // answered; its client sends it again.
    auto discarded = store_->discard_staged();
    if (!discarded.ok()) return discarded.status();
    if (*discarded > 0)
      log_line(LogLevel::kInfo, kLog,
               std::to_string(*discarded) + " unanswered submission(s) from before the restart discarded");
    auto extended = store_->extend_leases(unix_now() + options_.lease_s);
    if (!extended.ok()) return extended.status();
    if (*extended > 0)
      log_line(LogLevel::kInfo, kLog,
               std::to_string(*extended) + " lease(s) held from before the restart: waiting for their heartbeats");
    auto sr = bus_.publisher<SubmissionReply>(topics::kSubmissionReplies);
    if (!sr.ok()) return sr.status();
    submission_replies_ = std::move(sr).value();
    auto cr = bus_.publisher<ControlReply>(topics::kControlReplies);
    if (!cr.ok()) return cr.status();
    control_replies_ = std::move(cr).value();
    auto lg = bus_.publisher<LeaseGrant>(topics::kLeaseGrants);
    if (!lg.ok()) return lg.status();
    grants_ = std::move(lg).value();
    auto rv = bus_.publisher<LeaseRevocation>(topics::kLeaseRevocations);
    if (!rv.ok()) return rv.status();
    revocations_ = std::move(rv).value();
    auto tp = bus_.publisher<SchedulerTelemetry>(topics::kSchedulerTelemetry);
    if (!tp.ok()) return tp.status();
    telemetry_ = std::move(tp).value();
    worker_ = std::thread([this] { work(); });
    preparer_ = std::thread([this] { prepare_submissions(); });
    // Subscriptions last (dependency order): callbacks may fire as soon as they exist.
    if (Status st = add<QueueSubmission>(topics::kSubmissions, subs_[0]); !st.ok()) return st;
    if (Status st = add<ControlRequest>(topics::kControlRequests, subs_[1]); !st.ok()) return st;
    if (Status st = add<LeaseRequest>(topics::kLeaseRequests, subs_[2]); !st.ok()) return st;
    if (Status st = add<Heartbeat>(topics::kHeartbeats, subs_[3]); !st.ok()) return st;
    if (Status st = follow_credits(); !st.ok()) return st;
    return add<JobResult>(topics::kJobResults, subs_[4]);
  }

  // Reverse teardown: subscriptions first (no more callbacks), then the threads, then publishers.
  void stop() {
    for (auto& s : subs_) s = Subscription();
    credit_sub_ = Subscription();
    {
      std::lock_guard lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    prepare_cv_.notify_all();
    if (preparer_.joinable()) preparer_.join();
    if (worker_.joinable()) worker_.join();
    log_line(LogLevel::kInfo, kLog,
             "stopped: " + std::to_string(handled_) + " requests handled, " + std::to_string(errors_) + " refused, " +
                 std::to_string(batches_) + " batches (largest " + std::to_string(largest_batch_) + " requests, " +
                 std::to_string(static_cast<int>(slowest_batch_ms_)) + " ms the slowest)");
  }

 private:
  template <class T>
  Status add(std::string_view topic, Subscription& out) {
    auto sub = bus_.subscribe<T>(topic, [this](const T& sample) {
      {
        std::lock_guard lock(mu_);
        if constexpr (std::is_same_v<T, QueueSubmission>)
          to_prepare_.push_back(sample);
        else
          queue_.emplace_back(sample);
      }
      if constexpr (std::is_same_v<T, QueueSubmission>)
        prepare_cv_.notify_one();
      else
        cv_.notify_one();
    });
    if (!sub.ok()) return sub.status();
    out = std::move(sub).value();
    return Status::success();
  }

  // Learners' InsertCredits, latest per job, for placing actors where data is needed. Kept apart
  // from the request queue: they are frequent (about 10 a second per job) and need no Store.
  Status follow_credits() {
    auto sub = bus_.subscribe<InsertCredit>(topics::kCredit, [this](const InsertCredit& c) {
      std::lock_guard lock(credits_mu_);
      credits_[c.job_id] =
          JobNeed{c.learner_idle, c.held, unix_now(), c.achieved_updates_per_insert, c.updates_per_insert};
    });
    if (!sub.ok()) return sub.status();
    credit_sub_ = std::move(sub).value();
    return Status::success();
  }

  // A running job's need for data, from its learner's latest InsertCredit (none heard in 5 s: unknown).
  struct JobNeed {
    float idle = 0;  // the learner's recent share of time waiting for data
    bool held = false;
    double unix_s = 0;
    float achieved = 0, target = 0;  // updates per env step
  };
  std::map<std::string, JobRatio> ratios() {
    std::lock_guard lock(credits_mu_);
    std::map<std::string, JobRatio> out;
    for (const auto& [job, n] : credits_) out[job] = JobRatio{n.achieved, n.target, n.held};
    return out;
  }
  std::optional<JobNeed> need_of(const std::string& job_id, double now) {
    std::lock_guard lock(credits_mu_);
    auto it = credits_.find(job_id);
    if (it == credits_.end() || now - it->second.unix_s > 5.0) return std::nullopt;
    return it->second;
  }
  // Saturated: its learner holds its actors back and is busy, so another actor would only wait.
  // Starving: its learner waits for data a quarter of the time or more.
  bool saturated(const std::string& job_id, uint32_t actors, double now) {
    auto n = need_of(job_id, now);
    return actors >= 1 && n && n->held && n->idle < 0.05f;
  }
  bool starving(const std::string& job_id, uint32_t actors, double now) {
    auto n = need_of(job_id, now);
    return actors == 0 || (n && n->idle >= 0.25f);
  }

  // Cutting a submission's songs into clips takes tens of milliseconds for thousands of clips: it
  // runs here (Store::prepare needs no database), so that the worker goes on granting leases
  // meanwhile and only stores the prepared submission. Submissions stay in arrival order among
  // themselves; a client waits for its SubmissionReply before it refers to the queue.
  void prepare_submissions() {
    std::unique_lock lock(mu_);
    for (;;) {
      prepare_cv_.wait(lock, [&] { return stopping_ || !to_prepare_.empty(); });
      if (stopping_) return;
      QueueSubmission s = std::move(to_prepare_.front());
      to_prepare_.pop_front();
      lock.unlock();
      PreparedSubmission p = Store::prepare(std::move(s));
      lock.lock();
      queue_.emplace_back(std::move(p));
      cv_.notify_one();
    }
  }

  void work() {
    auto next_sweep = std::chrono::steady_clock::now();
    const auto every = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(options_.expire_every_s));
    std::vector<Request> batch;
    for (;;) {
      batch.clear();
      {
        std::unique_lock lock(mu_);
        cv_.wait_until(lock, next_sweep, [&] { return stopping_ || !queue_.empty() || !staging_.empty(); });
        if (stopping_) return;
        while (!queue_.empty() && batch.size() < options_.max_batch) {
          batch.push_back(std::move(queue_.front()));
          queue_.pop_front();
        }
      }
      if (!batch.empty() || !staging_.empty()) handle_batch(batch);
      if (std::chrono::steady_clock::now() >= next_sweep) {
        sweep();
        next_sweep = std::chrono::steady_clock::now() + every;
      }
    }
  }

  // Group commit: everything that queued up while the previous batch committed, and the next part
  // of a submission being stored, are handled in one Store transaction (one fsync for all), and the
  // replies, held back meanwhile, go out only after it committed. If the batch does not commit, its
  // requests are handled again one at a time, each Store call its own transaction, so that each gets
  // its own answer (or error).
  void handle_batch(std::vector<Request>& batch) {
    const auto t0 = std::chrono::steady_clock::now();
    handled_ += batch.size();
    ++batches_;
    largest_batch_ = std::max<uint64_t>(largest_batch_, batch.size());
    if (options_.max_batch == 1 || !commit_batch(batch)) {
      for (auto& r : batch) std::visit([this](auto& x) { handle(x); }, r);
      if (!staging_.empty() && store_part()) staging_.pop_front();
    }
    const auto took = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    slowest_batch_ms_ = std::max(slowest_batch_ms_, took);
  }

  // Handles `batch` and the next submission part inside one Store::batch and sends what they
  // produced once it committed. False (nothing sent, nothing committed, the submission's progress
  // as before) when it did not commit.
  bool commit_batch(std::vector<Request>& batch) {
    std::optional<StagedSubmission> before;  // the progress of the front submission, for a rollback
    bool submission_done = false;
    batching_ = true;
    const Status st = store_->batch([&] {
      for (auto& r : batch) std::visit([this](auto& x) { handle(x); }, r);
      if (!staging_.empty()) {
        before = staging_.front().progress;
        submission_done = store_part();
      }
      return Status::success();
    });
    batching_ = false;
    std::vector<Outgoing> out;
    out.swap(outbox_);
    if (!st.ok()) {
      if (before) staging_.front().progress = *before;
      refuse("a batch of " + std::to_string(batch.size()) + " requests did not commit (" + st.message() +
             "); handling them one at a time");
      return false;
    }
    if (submission_done) staging_.pop_front();
    for (const auto& m : out) std::visit([this](const auto& x) { write_now(x); }, m);
    return true;
  }

  // Stores the next part of the oldest submission in staging_ (Store::submit_part): a 2,089-clip
  // queue is thousands of inserts, tens of milliseconds that would hold up every lease request
  // queued behind it; in parts of submit_part_jobs, leases are granted between the parts. True when
  // the submission is done (its reply sent, or its error), false while parts remain.
  bool store_part() {
    Staging& sub = staging_.front();
    const QueueSubmission& s = sub.prepared.submission;
    auto res = store_->submit_part(sub.prepared, sub.progress, options_.submit_part_jobs, unix_now());
    if (res.ok() && !res->has_value()) return false;
    SubmissionReply r;
    r.request_id = s.request_id;
    if (!res.ok()) {
      r.error = res.status().message();
      refuse("submission " + s.request_id + " from " + s.client + " refused: " + r.error);
      if (!sub.progress.queue_id.empty())  // parts stored before this one: a staged queue nobody may see
        if (auto d = store_->discard_staged(); !d.ok())
          refuse("discarding a failed submission: " + d.status().message());
    } else {
      const SubmitResult& done = **res;
      r.queue_id = done.queue_id;
      r.songs_accepted = done.songs_accepted;
      r.jobs_created = done.duplicate ? 0 : done.jobs_created;
      r.rejected = done.rejected;
      log_line(LogLevel::kInfo, kLog,
               std::string(done.duplicate ? "repeated submission " : "submission ") + s.request_id + " -> queue " +
                   r.queue_id + " (" + std::to_string(r.songs_accepted) + " songs, " +
                   std::to_string(done.jobs_created) + " jobs)");
    }
    send(std::move(r));
    return true;
  }

  // Lease expiry, then the actors and collectors: drop the silent ones, move those of jobs that
  // stopped running, and even out the rest over the running jobs.
  void sweep() {
    const double now = unix_now();
    auto n = store_->expire(now);
    if (!n.ok())
      refuse("expiry sweep: " + n.status().message());
    else if (*n > 0)
      log_line(LogLevel::kInfo, kLog, std::to_string(*n) + " expired lease(s) put back in the queue");
    if (n.ok()) expirations_ += static_cast<uint64_t>(*n);
    if (now - telemetry_unix_s_ >= 1.0) {
      publish_telemetry(now);
      telemetry_unix_s_ = now;
    }
    for (auto it = members_.begin(); it != members_.end();)
      it = now - it->second.last_seen_unix_s > 3 * options_.lease_s ? members_.erase(it) : std::next(it);
    for (auto it = actors_.begin(); it != actors_.end();) {
      if (it->second.expires_unix_s < now) {
        log_line(LogLevel::kInfo, kLog,
                 std::string(role_name(it->second.role)) + " " + it->first + " went silent; its slot on " +
                     it->second.job_id + " is free");
        it = actors_.erase(it);
      } else {
        ++it;
      }
    }
    for (WorkerRole role : {WorkerRole::kActor, WorkerRole::kCollector}) rebalance(role, now);
  }

  // The workers of `role` (actors or collectors) of jobs that stopped running move to running jobs
  // of the kind they feed, and the rest are evened out over those jobs.
  void rebalance(WorkerRole role, double now) {
    auto running = running_jobs(fed_kind(role));
    if (!running.ok()) {
      refuse("rebalancing: " + running.status().message());
      return;
    }
    const std::set<std::string> is_running(running->begin(), running->end());
    std::vector<std::string> orphans;
    for (const auto& [worker, slot] : actors_)
      if (slot.role == role && !is_running.count(slot.job_id)) orphans.push_back(worker);
    for (const auto& worker : orphans) {
      const std::string old = actors_[worker].job_id;
      actors_.erase(worker);
      if (!assign_actor(worker, role, *running, "rebalance", now, old + " is no longer running"))
        revoke(worker, "", old, "job " + old + " is no longer running and no other job needs " + role_name(role) + "s");
    }
    if (running->size() < 2) return;
    move_to_data_need(role, *running, now);
    // Even out: move the newest worker of the fullest job to the emptiest until they differ by <= 1,
    // but never onto a saturated job nor off a starving one (that would undo move_to_data_need).
    for (int moves = 0; moves < static_cast<int>(actors_.size()); ++moves) {
      auto by_job = actors_by_job(role, *running);
      auto [lo, hi] = std::minmax_element(
          by_job.begin(), by_job.end(), [](const auto& a, const auto& b) { return a.second.size() < b.second.size(); });
      if (hi->second.size() <= lo->second.size() + 1) break;
      const auto lo_n = static_cast<uint32_t>(lo->second.size()), hi_n = static_cast<uint32_t>(hi->second.size());
      if (saturated(lo->first, std::max<uint32_t>(1, lo_n), now) || (lo_n > 0 && starving(hi->first, hi_n, now))) break;
      send_actor_grant(newest_of(hi->second), role, lo->first, "rebalance", now);
    }
  }

  // Running job -> its workers of `role`.
  std::map<std::string, std::vector<std::string>> actors_by_job(WorkerRole role,
                                                                const std::vector<std::string>& running) {
    std::map<std::string, std::vector<std::string>> by_job;
    for (const auto& j : running) by_job[j];
    for (const auto& [worker, slot] : actors_)
      if (slot.role == role && by_job.count(slot.job_id)) by_job[slot.job_id].push_back(worker);
    return by_job;
  }

  std::string newest_of(const std::vector<std::string>& workers) {
    std::string newest = workers.front();
    for (const auto& w : workers)
      if (actors_[w].assigned_seq > actors_[newest].assigned_seq) newest = w;
    return newest;
  }

  // Placement by the learners' credit: one actor a sweep moves from a saturated job with two or
  // more actors (they wait for its learner) to the most starving job, at most every 5 s so that
  // the learners' next credits show the effect before the next move.
  void move_to_data_need(WorkerRole role, const std::vector<std::string>& running, double now) {
    double& last_move = last_need_move_unix_s_[role == WorkerRole::kCollector ? 1 : 0];
    if (now - last_move < 5.0) return;
    auto by_job = actors_by_job(role, running);
    std::string from, to;
    float to_idle = -1;
    for (const auto& [job, workers] : by_job) {
      const auto n = static_cast<uint32_t>(workers.size());
      if (n >= 2 && saturated(job, n, now) && (from.empty() || n > by_job[from].size())) from = job;
      if (starving(job, n, now)) {
        const auto need = need_of(job, now);
        const float idle = n == 0 ? 2.0f : need ? need->idle : 0.0f;
        if (idle > to_idle) to = job, to_idle = idle;
      }
    }
    if (from.empty() || to.empty()) return;
    const std::string w = newest_of(by_job[from]);
    log_line(
        LogLevel::kInfo, kLog,
        std::string(role_name(role)) + " " + w + " moves from " + from + " (saturated) to " + to + " (needs data)");
    send_actor_grant(w, role, to, "rebalance", now);
    last_move = now;
  }

  // Jobs of `kind` under lease (specialists: the ones actors feed; dagger jobs: collectors'), in
  // submission order.
  Result<std::vector<std::string>> running_jobs(JobKind kind) {
    auto leased = store_->leased_jobs();
    if (!leased.ok()) return leased.status();
    std::vector<std::string> out;
    for (const auto& j : *leased)
      if (j.kind == kind) out.push_back(j.job_id);
    return out;
  }

  // Points `worker` (of `role`) at the job of `running` (running_jobs() of the kind it feeds) with the
  // fewest workers of its role (below the per-job cap). False when no job can take it.
  bool assign_actor(const std::string& worker, WorkerRole role, const std::vector<std::string>& running,
                    const std::string& request_id, double now, const std::string& why) {
    std::map<std::string, uint32_t> count;
    for (const auto& j : running) count[j] = 0;
    for (const auto& [w, slot] : actors_)
      if (w != worker && slot.role == role && count.count(slot.job_id)) ++count[slot.job_id];
    // Jobs that need data first (an actor placed on a saturated job would only wait), then the
    // fewest actors, then the hungrier learner; submission order breaks ties (older jobs first).
    std::string best;
    bool best_saturated = false;
    float best_idle = 0;
    for (const auto& j : running) {
      if (options_.max_actors_per_job > 0 && count[j] >= options_.max_actors_per_job) continue;
      const bool sat = saturated(j, count[j], now);
      const auto n = need_of(j, now);
      const float idle = n ? n->idle : 0.0f;
      const bool better =
          best.empty() || (!sat && best_saturated) ||
          (sat == best_saturated && (count[j] < count[best] || (count[j] == count[best] && idle > best_idle)));
      if (better) best = j, best_saturated = sat, best_idle = idle;
    }
    if (best.empty()) return false;
    if (!why.empty())
      log_line(LogLevel::kInfo, kLog,
               std::string(role_name(role)) + " " + worker + " moves to " + best + " (" + why + ")");
    send_actor_grant(worker, role, best, request_id, now);
    return true;
  }

  void send_actor_grant(const std::string& worker, WorkerRole role, const std::string& job_id,
                        const std::string& request_id, double now) {
    ActorSlot& slot = actors_[worker];
    slot.role = role;
    if (slot.job_id != job_id || slot.lease_id.empty()) {
      slot.job_id = job_id;
      slot.lease_id = "actor-" + std::to_string(++actor_leases_);
      slot.assigned_seq = actor_leases_;
    }
    slot.expires_unix_s = now + options_.lease_s;
    LeaseGrant grant;
    grant.request_id = request_id;
    grant.worker_id = worker;
    grant.lease_id = slot.lease_id;
    grant.job_id = job_id;
    grant.kind = fed_kind(role);
    grant.role = role;
    grant.lease_timeout_s = options_.lease_s;
    if (auto job = store_->job(job_id); job.ok()) {
      grant.clip_spec = Clip{job->song_id, job->clip_index, job->clip_start_step, job->clip_num_steps};
      grant.seed = job_seed(job_id);
      if (auto song = store_->song(job->queue_id, job->song_id); song.ok()) grant.song_spec = std::move(song).value();
    }
    send(std::move(grant));
  }

  void revoke(const std::string& worker, const std::string& lease_id, const std::string& job_id,
              const std::string& reason) {
    send(LeaseRevocation{worker, lease_id, job_id, reason});
  }

  // Every reply, grant and revocation goes through send(): inside a batch it waits in outbox_ until
  // the batch committed (nobody may see a grant that a rollback could undo); otherwise it is written
  // at once.
  template <class T>
  void send(T message) {
    if (batching_)
      outbox_.emplace_back(std::move(message));
    else
      write_now(message);
  }
  void write_now(const SubmissionReply& r) {
    if (Status st = submission_replies_.write(r); !st.ok()) refuse("writing a submission reply: " + st.message());
  }
  void write_now(const ControlReply& r) {
    if (Status st = control_replies_.write(r); !st.ok()) refuse("writing a control reply: " + st.message());
  }
  void write_now(const LeaseGrant& g) {
    ++grants_sent_;
    if (Status st = grants_.write(g); !st.ok()) refuse("writing a lease grant: " + st.message());
  }
  void write_now(const LeaseRevocation& r) {
    if (Status st = revocations_.write(r); !st.ok()) refuse("writing a revocation: " + st.message());
  }

  void refuse(const std::string& why) {
    ++errors_;
    limiter_.log(LogLevel::kWarn, kLog, why);
  }

  // A submission, cut into clips already: stored in parts by store_part(), answered when the last
  // part is. A copy of one being stored (the client re-sends every 2 s) is answered by that reply.
  void handle(const PreparedSubmission& p) {
    for (const Staging& sub : staging_)
      if (sub.prepared.submission.request_id == p.submission.request_id) return;
    staging_.push_back(Staging{p, {}});  // a copy: a batch that does not commit handles `p` again
  }

  // The workers heard from; an actor's (or collector's) job is the scheduler's own assignment (its
  // heartbeat may be a period behind a move).
  std::vector<FleetMember> fleet() const {
    std::vector<FleetMember> out;
    for (const auto& [id, m] : members_) {
      out.push_back(m);
      if (!feeds_jobs(m.role)) continue;
      auto slot = actors_.find(id);
      out.back().job_ids.clear();
      if (slot != actors_.end()) out.back().job_ids.push_back(slot->second.job_id);
    }
    return out;
  }

  void handle(const ControlRequest& c) {
    ControlReply r;
    r.request_id = c.request_id;
    Status st;
    if (c.verb == "status") {
      auto body = status_json(*store_, c.target, fleet(), ratios());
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
    send(std::move(r));
  }

  // A worker is a fleet member from its first request or heartbeat on.
  FleetMember& seen(const std::string& worker, WorkerRole role, const std::string& host, double now) {
    FleetMember& m = members_[worker];
    m.worker_id = worker;
    m.role = role;
    m.host = host;
    m.last_seen_unix_s = now;
    return m;
  }

  // An actor or collector: a worker that already has a live slot gets the same assignment again
  // (its earlier grant may have been lost); otherwise the running job of the kind it feeds
  // (specialists for actors, dagger jobs for collectors) that needs it most.
  void handle_feeder(const LeaseRequest& l) {
    const JobKind kind = fed_kind(l.role);
    if (!l.kinds.empty() && std::find(l.kinds.begin(), l.kinds.end(), kind) == l.kinds.end()) {
      refuse(std::string(role_name(l.role)) + " " + l.worker_id + " asked for kinds it cannot feed (a " +
             role_name(l.role) + " feeds " + kind_name(kind) + " jobs)");
      return;
    }
    auto it = actors_.find(l.worker_id);
    if (it != actors_.end() && it->second.role == l.role) {
      send_actor_grant(l.worker_id, l.role, it->second.job_id, l.request_id, unix_now());
      return;
    }
    if (it != actors_.end()) actors_.erase(it);  // the same id in another role: a new worker
    auto running = running_jobs(kind);
    if (!running.ok()) {
      refuse("assigning " + std::string(role_name(l.role)) + " " + l.worker_id + ": " + running.status().message());
      return;
    }
    assign_actor(l.worker_id, l.role, *running, l.request_id, unix_now(), "");
  }

  void handle(const LeaseRequest& l) {
    seen(l.worker_id, l.role, l.host, unix_now());
    if (feeds_jobs(l.role)) {
      handle_feeder(l);
      return;
    }
    for (uint32_t i = 0; i < l.slots; ++i) {
      auto g = store_->grant(l.worker_id, l.kinds, unix_now(), options_.lease_s);
      if (!g.ok()) {
        refuse("lease request " + l.request_id + " from " + l.worker_id + ": " + g.status().message());
        return;
      }
      if (!g->has_value()) return;  // nothing runnable
      const JobRecord& job = **g;
      auto song = store_->song(job.queue_id, job.song_id);
      auto config = song.ok() ? grant_config(job) : Result<std::string>(song.status());
      if (!config.ok()) {
        // The job cannot be described; give it back so that it is not held by nobody until expiry.
        (void)store_->finish(job.lease_id, JobOutcome::kFailed, "scheduler: " + config.status().message());
        refuse("grant of " + job.job_id + ": " + config.status().message());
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
      grant.config = std::move(config).value();
      grant.resume_checkpoint_version = job.checkpoint_version;
      grant.lease_timeout_s = options_.lease_s;
      log_line(LogLevel::kInfo, kLog,
               "granted " + job.job_id + " to " + l.worker_id + " (lease " + job.lease_id +
                   (job.checkpoint_version ? ", resuming v" + std::to_string(job.checkpoint_version) : "") + ")");
      send(std::move(grant));
    }
  }

  // A learner's grant config: the job's targets and, for a dagger job, its expert, the student's
  // algorithm and its queue's dagger.* keys.
  Result<std::string> grant_config(const JobRecord& job) {
    if (job.kind != JobKind::kDagger) return job_config(job);
    auto queue = store_->queue_config(job.queue_id);
    if (!queue.ok()) return queue.status();
    auto kv = parse_key_values(*queue, "the config of queue " + job.queue_id);
    if (!kv.ok()) return kv.status();
    return job_config(job, *kv);
  }

  void handle(const Heartbeat& h) {
    const double now = unix_now();
    FleetMember& m = seen(h.worker_id, h.role, h.host, now);
    m.job_ids.clear();
    for (const auto& l : h.leases) m.job_ids.push_back(l.job_id);
    if (feeds_jobs(h.role)) {
      for (const auto& l : h.leases) {
        auto it = actors_.find(h.worker_id);
        if (it != actors_.end() && it->second.lease_id == l.lease_id) {
          it->second.expires_unix_s = now + options_.lease_s;
          continue;
        }
        if (it == actors_.end()) {
          // Not known (this scheduler restarted since it was assigned): adopt it if its job runs
          // and is of the kind it feeds.
          auto running = running_jobs(fed_kind(h.role));
          if (running.ok() && std::find(running->begin(), running->end(), l.job_id) != running->end()) {
            actors_[h.worker_id] = ActorSlot{h.role, l.job_id, l.lease_id, now + options_.lease_s, ++actor_leases_};
            continue;
          }
        }
        revoke(h.worker_id, l.lease_id, l.job_id,
               std::string(role_name(h.role)) + " lease " + l.lease_id + " is not held");
      }
      return;
    }
    for (const auto& l : h.leases) {
      Status st = store_->renew(l.lease_id, now, options_.lease_s);
      if (st.ok()) st = store_->progress(l.lease_id, l.env_steps, l.best_f1, l.checkpoint_version);
      if (!st.ok()) {
        refuse("heartbeat from " + h.worker_id + ": " + st.message());
        if (st.code() == ErrorCode::kNotFound) revoke(h.worker_id, l.lease_id, l.job_id, st.message());
      }
    }
  }

  void handle(const JobResult& j) {
    if (Status st = store_->progress(j.lease_id, j.env_steps, j.final_f1, j.checkpoint_version); !st.ok()) {
      refuse("result for " + j.job_id + " from " + j.worker_id + ": " + st.message());
      return;
    }
    Status finished = store_->finish(j.lease_id, j.outcome, j.reason);
    if (finished.ok() && j.outcome == JobOutcome::kFailed) {
      failures_.push_back(JobFailure{j.job_id, j.worker_id, j.reason, unix_now()});
      while (failures_.size() > kRecentFailures) failures_.pop_front();
    }
    if (!finished.ok())
      refuse("result for " + j.job_id + " from " + j.worker_id + ": " + finished.message());
    else
      log_line(LogLevel::kInfo, kLog,
               "job " + j.job_id + " " + outcome_name(j.outcome) + " (" + j.worker_id + ", " +
                   std::to_string(j.env_steps) + " env steps, F1 " + std::to_string(j.final_f1) +
                   (j.reason.empty() ? "" : ": " + j.reason) + ")");
  }

  // Once a second, for `pianola monitor` (which only subscribes): jobs by state, the fleet, counters
  // and the latest failures.
  void publish_telemetry(double now) {
    SchedulerTelemetry t;
    t.scheduler_id = options_.scheduler_id;
    if (auto counts = store_->queue_counts(); counts.ok()) {
      t.queues = static_cast<uint32_t>(counts->size());
      for (const auto& q : *counts) {
        t.queued += q.queued;
        t.leased += q.leased;
        t.succeeded += q.succeeded;
        t.failed += q.failed;
        t.cancelled += q.cancelled;
        t.below_target += q.below_target;
        t.skipped += q.skipped;
      }
    }
    t.workers = static_cast<uint32_t>(members_.size());
    for (const auto& [worker, slot] : actors_) ++(slot.role == WorkerRole::kCollector ? t.collectors : t.actors);
    t.requests_handled = handled_;
    t.grants = grants_sent_;
    t.expirations = expirations_;
    t.refused = errors_;
    t.recent_failures.assign(failures_.begin(), failures_.end());
    t.unix_s = now;
    (void)telemetry_.write(t);  // best effort, like all telemetry
  }

  static constexpr size_t kRecentFailures = 20;

  Bus& bus_;
  const SchedulerOptions options_;
  std::unique_ptr<Store> store_;  // used by the worker thread only
  Publisher<SubmissionReply> submission_replies_;
  Publisher<ControlReply> control_replies_;
  Publisher<LeaseGrant> grants_;
  Publisher<LeaseRevocation> revocations_;
  Publisher<SchedulerTelemetry> telemetry_;
  Subscription subs_[5];
  Subscription credit_sub_;
  std::mutex credits_mu_;
  std::map<std::string, JobNeed> credits_;    // guarded by credits_mu_
  double last_need_move_unix_s_[2] = {0, 0};  // worker thread: actors, collectors
  std::thread worker_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Request> queue_;               // guarded by mu_
  std::deque<QueueSubmission> to_prepare_;  // guarded by mu_: submissions not yet cut into clips
  std::condition_variable prepare_cv_;
  std::thread preparer_;
  // Worker thread only: submissions being stored in parts, oldest first; only the front one has
  // parts in the database.
  struct Staging {
    PreparedSubmission prepared;
    StagedSubmission progress;
  };
  std::deque<Staging> staging_;
  // Worker thread only: while a batch runs (batching_), what it will send once it committed.
  bool batching_ = false;
  std::vector<Outgoing> outbox_;
  bool stopping_ = false;                     // guarded by mu_
  uint64_t handled_ = 0, errors_ = 0;         // worker thread (read after join)
  uint64_t batches_ = 0, largest_batch_ = 0;  // likewise
  double slowest_batch_ms_ = 0;               // likewise
  // Worker thread only:
  std::map<std::string, FleetMember> members_;  // by worker id, from heartbeats
  std::map<std::string, ActorSlot> actors_;     // by actor (or collector) worker id
  uint64_t actor_leases_ = 0;
  uint64_t grants_sent_ = 0, expirations_ = 0;
  std::deque<JobFailure> failures_;  // newest last, at most kRecentFailures
  double telemetry_unix_s_ = 0;
  LogRateLimiter limiter_{20};
};

}  // namespace

uint64_t job_seed(const std::string& job_id) { return fnv1a64(job_id); }

std::string job_config(const JobRecord& job, const std::map<std::string, std::string>& queue_config) {
  char f1[32];
  std::snprintf(f1, sizeof f1, "%.6g", static_cast<double>(job.target_f1));
  std::map<std::string, std::string> kv = {{std::string(kJobTargetF1Key), f1},
                                           {std::string(kJobStepBudgetKey), std::to_string(job.step_budget)}};
  if (job.kind != JobKind::kDagger) return format_key_values(kv);
  for (const auto& [k, v] : queue_config)
    if (k.rfind(kGrantDaggerPrefix, 0) == 0) kv[k] = v;
  if (!job.depends_on.empty()) kv["dagger.expert_job"] = job.depends_on;
  kv["learner.algorithm"] = "bc";
  return format_key_values(kv);
}

Result<std::string> status_json(Store& store, const std::string& queue_id, const std::vector<FleetMember>& fleet,
                                const std::map<std::string, JobRatio>& ratios) {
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
  std::snprintf(line, sizeof line, "%-20s %8s %7s %7s %9s %12s %7s %9s %7s\n", "QUEUE", "PRIORITY", "QUEUED", "LEASED",
                "SUCCEEDED", "BELOW_TARGET", "FAILED", "CANCELLED", "SKIPPED");
  text += line;
  for (size_t i = 0; i < queues.size(); ++i) {
    const auto& q = queues[i];
    out += (i ? "," : "") + std::string("{\"queue_id\":") + json_quote(q.queue_id) +
           ",\"request_id\":" + json_quote(q.request_id) + ",\"client\":" + json_quote(q.client) +
           ",\"priority\":" + std::to_string(q.priority) + ",\"collect\":" + (q.collect ? "true" : "false") +
           ",\"counts\":{\"queued\":" + std::to_string(q.queued) + ",\"leased\":" + std::to_string(q.leased) +
           ",\"succeeded\":" + std::to_string(q.succeeded) + ",\"below_target\":" + std::to_string(q.below_target) +
           ",\"failed\":" + std::to_string(q.failed) + ",\"cancelled\":" + std::to_string(q.cancelled) +
           ",\"skipped\":" + std::to_string(q.skipped) + "}}";
    std::snprintf(line, sizeof line, "%-20s %8d %7u %7u %9u %12u %7u %9u %7u\n", q.queue_id.c_str(), q.priority,
                  q.queued, q.leased, q.succeeded, q.below_target, q.failed, q.cancelled, q.skipped);
    text += line;
  }
  out += "],\"jobs\":[";
  std::snprintf(line, sizeof line, "\n%-24s %-10s %-12s %8s %6s %6s %10s %6s %11s  %s\n", "JOB", "KIND", "STATE",
                "ATTEMPTS", "CKPT", "F1", "ENV_STEPS", "ACTORS", "UPD/STEP", "WORKER / LAST ERROR");
  text += line;
  std::map<std::string, uint32_t> actors, collectors;  // job -> actors (collectors) feeding it
  for (const auto& m : fleet)
    if (feeds_jobs(m.role))
      for (const auto& j : m.job_ids) ++(m.role == WorkerRole::kCollector ? collectors : actors)[j];
  for (size_t i = 0; i < jobs->size(); ++i) {
    const auto& j = (*jobs)[i];
    const uint32_t n_actors = actors.count(j.job_id) ? actors[j.job_id] : 0;
    const uint32_t n_collectors = collectors.count(j.job_id) ? collectors[j.job_id] : 0;
    // The live ratio of a running job (achieved/target, "*" unthrottled), from its learner's credit.
    std::string ratio_json, ratio_text = "-";
    if (auto r = ratios.find(j.job_id); r != ratios.end() && j.state == kLeased) {
      char buf[96];
      std::snprintf(buf, sizeof buf, ",\"updates_per_env_step\":%.4f,\"target_updates_per_env_step\":%.4f",
                    static_cast<double>(r->second.achieved), static_cast<double>(r->second.target));
      ratio_json = buf;
      std::snprintf(buf, sizeof buf, "%.2f/%.2f%s", static_cast<double>(r->second.achieved),
                    static_cast<double>(r->second.target), r->second.held ? "" : "*");
      ratio_text = buf;
    }
    out += (i ? "," : "") + std::string("{\"job_id\":") + json_quote(j.job_id) +
           ",\"queue_id\":" + json_quote(j.queue_id) + ",\"kind\":" + json_quote(kind_name(j.kind)) +
           ",\"state\":" + json_quote(j.state) + ",\"song_id\":" + json_quote(j.song_id) +
           ",\"clip_index\":" + std::to_string(j.clip_index) + ",\"attempts\":" + std::to_string(j.attempts) +
           ",\"checkpoint_version\":" + std::to_string(j.checkpoint_version) +
           ",\"best_f1\":" + std::to_string(j.best_f1) + ",\"env_steps\":" + std::to_string(j.env_steps) +
           ",\"actors\":" + std::to_string(n_actors) + ",\"collectors\":" + std::to_string(n_collectors) +
           ",\"depends_on\":" + json_quote(j.depends_on) + ",\"leases\":" + std::to_string(j.leases) + ratio_json +
           ",\"expirations\":" + std::to_string(j.expirations) + ",\"worker\":" + json_quote(j.worker_id) +
           ",\"last_error\":" + json_quote(j.last_error) + ",\"errors\":[";
    for (size_t e = 0; e < j.errors.size(); ++e) out += (e ? "," : "") + json_quote(j.errors[e]);
    out += "]}";
    const std::string who = j.worker_id.empty() ? j.last_error : j.worker_id;
    std::snprintf(line, sizeof line, "%-24s %-10s %-12s %8u %6llu %6.3f %10llu %6u %11s  %s\n", j.job_id.c_str(),
                  kind_name(j.kind), j.state.c_str(), j.attempts, static_cast<unsigned long long>(j.checkpoint_version),
                  static_cast<double>(j.best_f1), static_cast<unsigned long long>(j.env_steps), n_actors + n_collectors,
                  ratio_text.c_str(), who.c_str());
    text += line;
  }
  out += "],\"fleet\":[";
  if (!fleet.empty()) {
    std::snprintf(line, sizeof line, "\n%-40s %-9s %-16s %7s  %s\n", "WORKER", "ROLE", "HOST", "SEEN_S", "JOBS");
    text += line;
  }
  const double now = unix_now();
  for (size_t i = 0; i < fleet.size(); ++i) {
    const auto& m = fleet[i];
    std::string jobs_list, jobs_json;
    for (size_t k = 0; k < m.job_ids.size(); ++k) {
      jobs_list += (k ? "," : "") + m.job_ids[k];
      jobs_json += (k ? "," : "") + json_quote(m.job_ids[k]);
    }
    out += (i ? "," : "") + std::string("{\"worker\":") + json_quote(m.worker_id) +
           ",\"role\":" + json_quote(role_name(m.role)) + ",\"host\":" + json_quote(m.host) +
           ",\"last_seen_unix_s\":" + std::to_string(m.last_seen_unix_s) + ",\"jobs\":[" + jobs_json + "]}";
    std::snprintf(line, sizeof line, "%-40s %-9s %-16s %7.1f  %s\n", m.worker_id.c_str(), role_name(m.role),
                  m.host.c_str(), now - m.last_seen_unix_s, jobs_list.c_str());
    text += line;
  }
  out += "],\"text\":" + json_quote(text) + "}";
  return out;
}

Status run_scheduler(Bus& bus, const SchedulerOptions& options, ShutdownSignal& shutdown) {
  if (options.db_path.empty()) return invalid_argument("the scheduler needs a database path (--db PATH)");
  if (!(options.lease_s > 0)) return invalid_argument("the lease timeout must be > 0 s");
  if (!(options.expire_every_s > 0)) return invalid_argument("the expiry interval must be > 0 s");
  if (options.max_batch == 0) return invalid_argument("max_batch must be >= 1 (1: every Store call commits alone)");
  if (options.submit_part_jobs == 0) return invalid_argument("submit_part_jobs must be >= 1");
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
