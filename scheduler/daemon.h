// The scheduler daemon: the Store (scheduler/store.h) behind pianola's queue, control and lease
// topics.
//
// DDS callbacks only copy each request into an in-memory queue; one worker thread owns the Store and
// handles the requests in arrival order (so the Store is used from one thread only), and runs
// Store::expire every expire_every_s on a timed wait of the same condition variable. Replies are
// written after the Store call returned, i.e. after its transaction committed: a client that got a
// SubmissionReply knows its queue is durable.
//
//   kSubmissions     QueueSubmission -> Store::submit -> kSubmissionReplies (same request_id; a
//                    repeated request_id gets the original queue id and creates nothing)
//   kControlRequests ControlRequest verb "status" (target: a queue id or empty), "cancel", "retry"
//                    (target: a queue or job id) -> kControlReplies; unknown verbs get ok = false
//   kLeaseRequests   LeaseRequest -> up to `slots` Store::grant calls -> one LeaseGrant per job
//   kHeartbeats      Heartbeat -> Store::renew for each lease id
//   kJobResults      JobResult -> Store::progress and Store::finish
//
// Bad input (a failed validation, an unknown lease or job) is answered with an error reply where the
// request has a reply topic, and otherwise logged (rate-limited) and counted; it never stops the
// daemon.
#pragma once

#include <cstdint>
#include <string>

#include "common/bus.h"
#include "common/shutdown.h"
#include "common/status.h"
#include "scheduler/store.h"

namespace pianola::scheduler {

struct SchedulerOptions {
  std::string db_path;                     // SQLite file (created if absent)
  double lease_s = 30;                     // lease timeout granted and renewed, seconds
  double expire_every_s = 1;               // seconds between expiry sweeps
  std::string scheduler_id = "scheduler";  // for logs and ControlRequest clients
  StoreOptions store;                      // how the database is opened
};

// Opens the store, creates the DDS entities and serves until `shutdown` is requested. Returns OK
// after an orderly shutdown, or the Status of a failure to open the store or create an entity.
Status run_scheduler(Bus& bus, const SchedulerOptions& options, ShutdownSignal& shutdown);

// The status body the daemon sends for verb "status" (exposed for tests and tools): JSON with
// "queues" (id, request_id, client, priority, counts by state), "jobs" and "text" (a human table).
Result<std::string> status_json(Store& store, const std::string& queue_id);

// A 64-bit seed derived from a job id (FNV-1a), stable across runs and processes.
uint64_t job_seed(const std::string& job_id);

}  // namespace pianola::scheduler
