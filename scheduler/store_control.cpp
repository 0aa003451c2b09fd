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
  static const std::string kByQueue =
      "UPDATE jobs SET state = 'queued', attempts = 0 WHERE queue_id = ?1 AND state IN ('failed', 'cancelled')";
  static const std::string kByJob =
      "UPDATE jobs SET state = 'queued', attempts = 0 WHERE job_id = ?1 AND state IN ('failed', 'cancelled')";
  if (!*is_queue) {
    auto state = impl.job_state(id, "retry (job)");
    if (!state.ok()) return state.status();
    if (!state->has_value())
      return not_found("scheduler store " + path_ + ": retry: '" + id + "' is neither a queue nor a job");
    if (**state != kFailed && **state != kCancelled)
      return invalid_argument("scheduler store " + path_ + ": retry: job '" + id + "' is " + **state +
                              ", not failed or cancelled");
  }
  auto r = impl.change(*is_queue ? kByQueue : kByJob, id, "retry");
  if (!r.ok()) return r.status();
  return tx.commit("retry");
}

}  // namespace pianola::scheduler
