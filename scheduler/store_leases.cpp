// Leases: grant, renew, progress, finish, expire, extend_leases, leased_jobs.
#include <cmath>
#include <cstdio>

#include "scheduler/store_internal.h"

namespace pianola::scheduler {
namespace {

using store_internal::Conn;
using store_internal::kJobColumns;
using store_internal::Query;
using store_internal::Transaction;

uint32_t kind_mask(const std::vector<JobKind>& kinds) {
  if (kinds.empty()) return ~0u;
  uint32_t mask = 0;
  for (JobKind k : kinds)
    if (static_cast<uint32_t>(k) < 32) mask |= 1u << static_cast<uint32_t>(k);
  return mask;
}

// ---- grant's steps -------------------------------------------------------------------------------

// The job grant() hands out.
struct Pick {
  int64_t seq = 0;
  std::string queue_id;
  std::string depends_on;  // empty for none
};

// The best runnable job of a kind in `kinds`, or nullopt: each queue's best runnable job (an index
// seek per queue), then the best of those heads.
Result<std::optional<Pick>> pick_job(Conn& conn, const std::vector<JobKind>& kinds) {
  static const std::string kPick = R"sql(
WITH heads AS (
  SELECT q.last_granted AS last_granted,
         (SELECT j.seq FROM jobs j
           WHERE j.queue_id = q.queue_id AND j.state = 'queued' AND ((1 << j.kind) & ?1) != 0
             AND (j.depends_on IS NULL
                  OR EXISTS (SELECT 1 FROM jobs d WHERE d.job_id = j.depends_on AND d.state = 'succeeded'))
           ORDER BY j.priority DESC, j.seq LIMIT 1) AS head
  FROM queues q WHERE q.staged = 0)
SELECT j.seq, j.queue_id, COALESCE(j.depends_on, '') FROM heads h JOIN jobs j ON j.seq = h.head
ORDER BY j.priority DESC, h.last_granted, j.seq LIMIT 1)sql";
  auto st = conn.prepare(kPick, "grant (picking a job)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "grant (picking a job)");
  q.bind(1, static_cast<int64_t>(kind_mask(kinds)));
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return std::optional<Pick>();
  return std::optional<Pick>(Pick{q.i64(0), q.text(1), q.text(2)});
}

// Leases job `seq` to `worker_id` until `expires_unix_s`: a new lease id, one more lease counted.
Status lease_job(Conn& conn, int64_t seq, const std::string& worker_id, double expires_unix_s) {
  static const std::string kSql =
      "UPDATE jobs SET state = 'leased', lease_id = job_id || '#' || (leases + 1), worker_id = ?2, "
      "lease_expires_unix_s = ?3, leases = leases + 1 WHERE seq = ?1";
  auto st = conn.prepare(kSql, "grant (leasing the job)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "grant (leasing the job)");
  q.bind(1, seq).bind(2, worker_id).bind(3, expires_unix_s);
  return q.run();
}

// The queue granted most recently goes last among queues of equal priority (round-robin fairness).
Status mark_granted(Conn& conn, const std::string& queue_id) {
  static const std::string kSql =
      "UPDATE queues SET last_granted = (SELECT MAX(last_granted) FROM queues) + 1 WHERE queue_id = ?1";
  auto r = conn.change(kSql, queue_id, "grant (queue fairness)");
  return r.ok() ? Status{} : r.status();
}

// Job `seq` as it is now, with its errors.
Result<JobRecord> read_leased(Conn& conn, int64_t seq) {
  JobRecord out;
  {
    static const std::string kSql = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE seq = ?1";
    auto st = conn.prepare(kSql, "grant (reading the job)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "grant (reading the job)");
    q.bind(1, seq);
    auto row = q.step();
    if (!row.ok()) return row.status();
    PIANOLA_CHECK(*row, "the job just leased is gone");
    out = Conn::read_job(q);
  }
  PIANOLA_RETURN_IF_ERROR(conn.load_errors(out));
  return out;
}

// ---- finish's steps ------------------------------------------------------------------------------

// A held lease's job.
struct Held {
  int64_t seq = 0;
  std::string job_id;
  uint32_t attempts = 0;
};

Result<std::optional<Held>> find_held(Conn& conn, const std::string& lease_id) {
  static const std::string kSql = "SELECT seq, job_id, attempts FROM jobs WHERE lease_id = ?1 AND state = 'leased'";
  auto st = conn.prepare(kSql, "finish (finding the lease)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "finish (finding the lease)");
  q.bind(1, lease_id);
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return std::optional<Held>();
  return std::optional<Held>(Held{q.i64(0), q.text(1), q.u32(2)});
}

// What a finished lease leaves: the job's next state, its attempts, and the reason to record
// (empty: none).
struct Ending {
  const char* state = kSucceeded;
  uint32_t attempts = 0;
  std::string error;
};

// nullopt for an outcome this store does not know.
std::optional<Ending> ending_of(JobOutcome outcome, const Held& held, const std::string& lease_id,
                                const std::string& reason, uint32_t max_attempts) {
  Ending e;
  e.attempts = held.attempts;
  if (outcome == JobOutcome::kFailed) {
    ++e.attempts;
    e.error = "attempt " + std::to_string(e.attempts) + " (lease " + lease_id + "): " + reason;
    e.state = e.attempts >= max_attempts ? kFailed : kQueued;
  } else if (outcome == JobOutcome::kCancelled) {
    e.state = kCancelled;
    if (!reason.empty()) e.error = "cancelled by the worker (lease " + lease_id + "): " + reason;
  } else if (outcome == JobOutcome::kBelowTarget) {
    e.state = kBelowTarget;  // finished; the checkpoint is kept (retry() gives it another budget)
    if (!reason.empty()) e.error = "below target (lease " + lease_id + "): " + reason;
  } else if (outcome == JobOutcome::kReleased) {
    e.state = kQueued;  // given back unfinished: no attempt counted, the checkpoint is kept
  } else if (outcome != JobOutcome::kSucceeded) {
    return std::nullopt;
  }
  return e;
}

Status end_lease(Conn& conn, const Held& held, const Ending& e) {
  {
    static const std::string kSql =
        "UPDATE jobs SET state = ?2, attempts = ?3, last_error = CASE WHEN ?4 = '' THEN last_error ELSE ?4 END, "
        "lease_id = NULL, worker_id = '', lease_expires_unix_s = 0 WHERE seq = ?1";
    auto st = conn.prepare(kSql, "finish (updating the job)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "finish (updating the job)");
    q.bind(1, held.seq).bind(2, e.state).bind(3, e.attempts).bind(4, e.error);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  if (!e.error.empty()) PIANOLA_RETURN_IF_ERROR(conn.add_error(held.job_id, e.error, "finish (recording the reason)"));
  return {};
}

// ---- expire's steps ------------------------------------------------------------------------------

struct Expired {
  int64_t seq;
  std::string job_id, lease_id, worker_id;
  double expires;
};

// Every lease that expired at or before now_unix_s, in submission order.
Result<std::vector<Expired>> find_expired(Conn& conn, double now_unix_s) {
  static const std::string kSql =
      "SELECT seq, job_id, lease_id, worker_id, lease_expires_unix_s FROM jobs "
      "WHERE state = 'leased' AND lease_expires_unix_s <= ?1 ORDER BY seq";
  auto st = conn.prepare(kSql, "expire (finding leases)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "expire (finding leases)");
  q.bind(1, now_unix_s);
  std::vector<Expired> expired;
  for (;;) {
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return expired;
    expired.push_back({q.i64(0), q.text(1), q.text(2), q.text(3), q.f64(4)});
  }
}

// Puts an expired lease's job back in the queue, counting the expiration and recording why.
Status requeue(Conn& conn, sqlite3_stmt* st, const Expired& e) {
  char when[64];
  std::snprintf(when, sizeof when, "%.3f", e.expires);
  const std::string reason = "lease " + e.lease_id + " of worker " + e.worker_id + " expired at " + when;
  {
    Query q(conn, st, "expire (requeueing)");
    q.bind(1, e.seq).bind(2, reason);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  return conn.add_error(e.job_id, reason, "expire (recording the reason)");
}

}  // namespace

// ---- leases ------------------------------------------------------------------------------------

Result<std::optional<JobRecord>> Store::grant(const std::string& worker_id, const std::vector<JobKind>& kinds,
                                              double now_unix_s, double lease_s) {
  if (worker_id.empty()) return invalid_argument("scheduler store " + path_ + ": grant: empty worker_id");
  if (!std::isfinite(now_unix_s) || !std::isfinite(lease_s) || lease_s <= 0)
    return invalid_argument("scheduler store " + path_ + ": grant: now and lease_s must be finite, lease_s > 0");
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("grant"));
  std::optional<Pick> picked;
  for (;;) {
    auto pick = pick_job(impl, kinds);
    if (!pick.ok()) return pick.status();
    if (!pick->has_value()) {
      PIANOLA_RETURN_IF_ERROR(tx.commit("grant"));  // dependents settled on the way are kept
      return std::optional<JobRecord>();
    }
    // A dependent is settled again before it runs (a database from before the floor, say): one
    // that is skipped now is not granted, and the next best is picked.
    if ((*pick)->depends_on.empty()) {
      picked = std::move(*pick);
      break;
    }
    auto skipped = impl.settle_dependents((*pick)->depends_on, "grant (settling dependents)");
    if (!skipped.ok()) return skipped.status();
    if (*skipped == 0) {
      picked = std::move(*pick);
      break;
    }
  }
  const Pick& p = *picked;
  PIANOLA_RETURN_IF_ERROR(lease_job(impl, p.seq, worker_id, now_unix_s + lease_s));
  PIANOLA_RETURN_IF_ERROR(mark_granted(impl, p.queue_id));
  auto out = read_leased(impl, p.seq);
  if (!out.ok()) return out.status();
  PIANOLA_RETURN_IF_ERROR(tx.commit("grant"));
  return std::optional<JobRecord>(std::move(out).value());
}

Status Store::renew(const std::string& lease_id, double now_unix_s, double lease_s) {
  if (!std::isfinite(now_unix_s) || !std::isfinite(lease_s) || lease_s <= 0)
    return invalid_argument("scheduler store " + path_ + ": renew: now and lease_s must be finite, lease_s > 0");
  static const std::string kSql =
      "UPDATE jobs SET lease_expires_unix_s = ?2 WHERE lease_id = ?1 AND state = 'leased' "
      "AND lease_expires_unix_s > ?3";
  PIANOLA_RETURN_IF_ERROR(impl_->check_batch("renew"));
  auto st = impl_->prepare(kSql, "renew");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "renew");
  q.bind(1, lease_id).bind(2, now_unix_s + lease_s).bind(3, now_unix_s);
  PIANOLA_RETURN_IF_ERROR(q.run());  // one statement: atomic alone (its own transaction, or part of a batch)
  if (q.changes() == 0)
    return not_found("scheduler store " + path_ + ": renew: lease '" + lease_id +
                     "' is not held (expired, finished, cancelled or unknown); stop the job");
  return {};
}

Status Store::progress(const std::string& lease_id, uint64_t env_steps, float best_f1, uint64_t checkpoint_version) {
  if (!std::isfinite(best_f1)) return invalid_argument("scheduler store " + path_ + ": progress: best_f1 not finite");
  static const std::string kSql =
      "UPDATE jobs SET env_steps = ?2, best_f1 = MAX(best_f1, ?3), "
      "checkpoint_version = MAX(checkpoint_version, ?4) WHERE lease_id = ?1 AND state = 'leased'";
  PIANOLA_RETURN_IF_ERROR(impl_->check_batch("progress"));
  auto st = impl_->prepare(kSql, "progress");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "progress");
  q.bind(1, lease_id).bind(2, env_steps).bind(3, best_f1).bind(4, checkpoint_version);
  PIANOLA_RETURN_IF_ERROR(q.run());  // one statement: atomic alone (its own transaction, or part of a batch)
  if (q.changes() == 0)
    return not_found("scheduler store " + path_ + ": progress: lease '" + lease_id + "' is not held");
  return {};
}

Status Store::finish(const std::string& lease_id, JobOutcome outcome, const std::string& reason) {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("finish"));
  auto held = find_held(impl, lease_id);
  if (!held.ok()) return held.status();
  if (!held->has_value())
    return not_found("scheduler store " + path_ + ": finish: lease '" + lease_id + "' is not held");
  const auto ending = ending_of(outcome, **held, lease_id, reason, options_.max_attempts);
  if (!ending)
    return invalid_argument("scheduler store " + path_ + ": finish: unknown outcome " +
                            std::to_string(static_cast<uint32_t>(outcome)));
  PIANOLA_RETURN_IF_ERROR(end_lease(impl, **held, *ending));
  auto settled = impl.settle_dependents((*held)->job_id, "finish (settling dependents)");
  if (!settled.ok()) return settled.status();
  return tx.commit("finish");
}

Result<int> Store::expire(double now_unix_s) {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("expire"));
  auto expired = find_expired(impl, now_unix_s);
  if (!expired.ok()) return expired.status();
  static const std::string kSql =
      "UPDATE jobs SET state = 'queued', expirations = expirations + 1, last_error = ?2, lease_id = NULL, "
      "worker_id = '', lease_expires_unix_s = 0 WHERE seq = ?1";
  auto st = impl.prepare(kSql, "expire (requeueing)");
  if (!st.ok()) return st.status();
  for (const Expired& e : *expired) PIANOLA_RETURN_IF_ERROR(requeue(impl, *st, e));
  PIANOLA_RETURN_IF_ERROR(tx.commit("expire"));
  return static_cast<int>(expired->size());
}

Result<int> Store::extend_leases(double until_unix_s) {
  if (!std::isfinite(until_unix_s))
    return invalid_argument("scheduler store " + path_ + ": extend_leases: the time must be finite");
  static const std::string kSql =
      "UPDATE jobs SET lease_expires_unix_s = ?1 WHERE state = 'leased' AND lease_expires_unix_s < ?1";
  PIANOLA_RETURN_IF_ERROR(impl_->check_batch("extend_leases"));
  auto st = impl_->prepare(kSql, "extend_leases");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "extend_leases");
  q.bind(1, until_unix_s);
  PIANOLA_RETURN_IF_ERROR(q.run());  // one statement: atomic alone (its own transaction, or part of a batch)
  return q.changes();
}

Result<std::vector<LeasedJob>> Store::leased_jobs() {
  static const std::string kSql =
      "SELECT job_id, kind, lease_id, worker_id FROM jobs WHERE state = 'leased' ORDER BY seq";
  auto st = impl_->prepare(kSql, "leased_jobs");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "leased_jobs");
  std::vector<LeasedJob> out;
  for (;;) {
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return out;
    out.push_back({q.text(0), static_cast<JobKind>(q.u32(1)), q.text(2), q.text(3)});
  }
}

}  // namespace pianola::scheduler
