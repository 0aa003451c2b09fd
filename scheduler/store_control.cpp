// The operator commands: cancel and retry, of a queue or one job.
#include "scheduler/store_internal.h"

namespace pianola::scheduler {

using store_internal::Transaction;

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
    if (**state != kFailed && **state != kCancelled && **state != kBelowTarget)
      return invalid_argument("scheduler store " + path_ + ": retry: job '" + id + "' is " + **state +
                              ", not failed, cancelled or below target");
  }
  auto r = impl.change(*is_queue ? kByQueue : kByJob, id, "retry");
  if (!r.ok()) return r.status();
  return tx.commit("retry");
}

}  // namespace pianola::scheduler
