// The operator commands: cancel and retry, of a queue or one job.
#include <string>
#include <vector>

#include "scheduler/store_internal.h"

namespace pianola::scheduler {

using store_internal::Transaction;

namespace {

// `sql` with its one "%s" replaced by `where`.
std::string format_where(const std::string& sql, const std::string& where) {
  const size_t p = sql.find("%s");
  return sql.substr(0, p) + where + sql.substr(p + 2);
}

}  // namespace

// ---- operator commands -------------------------------------------------------------------------

Status Store::cancel(const std::string& id) {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("cancel"));
  auto is_queue = impl.queue_exists(id, "cancel (queue)");
  if (!is_queue.ok()) return is_queue.status();
  static const std::string kByQueue =
      "UPDATE jobs SET state = 'cancelled', lease_id = NULL, worker_id = '', lease_expires_unix_s = 0 "
      "WHERE queue_id = ?1 AND state IN ('queued', 'leased')";
  static const std::string kByJob =
      "UPDATE jobs SET state = 'cancelled', lease_id = NULL, worker_id = '', lease_expires_unix_s = 0 "
      "WHERE job_id = ?1 AND state IN ('queued', 'leased')";
  if (!*is_queue) {
    auto state = impl.job_state(id, "cancel (job)");
    if (!state.ok()) return state.status();
    if (!state->has_value())
      return not_found("scheduler store " + path_ + ": cancel: '" + id + "' is neither a queue nor a job");
    if (**state != kQueued && **state != kLeased)
      return invalid_argument("scheduler store " + path_ + ": cancel: job '" + id + "' is already " + **state);
  }
  auto r = impl.change(*is_queue ? kByQueue : kByJob, id, "cancel");
  if (!r.ok()) return r.status();
  // Dependents of what was cancelled are skipped: in a cancelled queue, those of other queues.
  std::vector<std::string> ended = {id};
  if (*is_queue) {
    static const std::string kSql =
        "SELECT DISTINCT d.depends_on FROM jobs d JOIN jobs p ON p.job_id = d.depends_on "
        "WHERE p.queue_id = ?1 AND d.state = 'queued'";
    auto st = impl.prepare(kSql, "cancel (dependents)");
    if (!st.ok()) return st.status();
    store_internal::Query q(impl, *st, "cancel (dependents)");
    q.bind(1, id);
    ended.clear();
    for (;;) {
      auto row = q.step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      ended.push_back(q.text(0));
    }
  }
  for (const std::string& job : ended) {
    auto settled = impl.settle_dependents(job, "cancel (settling dependents)");
    if (!settled.ok()) return settled.status();
  }
  return tx.commit("cancel");
}

Status Store::retry(const std::string& id) {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("retry"));
  auto is_queue = impl.queue_exists(id, "retry (queue)");
  if (!is_queue.ok()) return is_queue.status();
  // A job below its target gets its queue's step budget again, on top of the steps it spent (it
  // resumes from its checkpoint, whose env steps count on).
  static const std::string kSet =
      "UPDATE jobs SET state = 'queued', attempts = 0, step_budget = CASE WHEN state = 'below_target' THEN "
      "env_steps + (SELECT q.step_budget FROM queues q WHERE q.queue_id = jobs.queue_id) ELSE step_budget END ";
  static const std::string kByQueue = kSet + "WHERE queue_id = ?1 AND state IN ('failed', 'cancelled', 'below_target')";
  static const std::string kByJob = kSet + "WHERE job_id = ?1 AND state IN ('failed', 'cancelled', 'below_target')";
  if (!*is_queue) {
    auto state = impl.job_state(id, "retry (job)");
    if (!state.ok()) return state.status();
    if (!state->has_value())
      return not_found("scheduler store " + path_ + ": retry: '" + id + "' is neither a queue nor a job");
    if (**state == kSkipped) {
      auto job = impl.select_jobs("WHERE job_id = ?1", &id, "retry (job)");
      if (!job.ok()) return job.status();
      const JobRecord& j = job->front();
      return invalid_argument("scheduler store " + path_ + ": retry: job '" + id + "' was skipped (" + j.last_error +
                              "); retry its dependency " + j.depends_on +
                              " instead, or submit again (a lower dagger.min_expert_f1 in the queue's config)");
    }
    if (**state != kFailed && **state != kCancelled && **state != kBelowTarget)
      return invalid_argument("scheduler store " + path_ + ": retry: job '" + id + "' is " + **state +
                              ", not failed, cancelled or below target");
  }
  // First the jobs skipped because of the ones retried (transitively): queued again, waiting for them.
  static const std::string kUnskip = R"sql(
WITH RECURSIVE retried(id) AS (
  SELECT job_id FROM jobs WHERE state IN ('failed', 'cancelled', 'below_target') AND %s
  UNION SELECT j.job_id FROM jobs j JOIN retried r ON j.depends_on = r.id WHERE j.state = 'skipped')
UPDATE jobs SET state = 'queued', attempts = 0
WHERE state = 'skipped' AND job_id IN (SELECT id FROM retried))sql";
  static const std::string kUnskipByQueue = format_where(kUnskip, "queue_id = ?1");
  static const std::string kUnskipByJob = format_where(kUnskip, "job_id = ?1");
  auto u = impl.change(*is_queue ? kUnskipByQueue : kUnskipByJob, id, "retry (dependents)");
  if (!u.ok()) return u.status();
  auto r = impl.change(*is_queue ? kByQueue : kByJob, id, "retry");
  if (!r.ok()) return r.status();
  return tx.commit("retry");
}

}  // namespace pianola::scheduler
