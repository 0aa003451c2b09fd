// The scheduler daemon: the Store (scheduler/store.h) behind pianola's queue, control and lease
// topics.
//
// DDS callbacks only copy each request into an in-memory queue; one worker thread owns the Store and
// handles the requests in arrival order (so the Store is used from one thread only), and runs
// Store::expire every expire_every_s on a timed wait of the same condition variable. A submission
// joins that queue once a second thread has cut its songs into clips (Store::prepare, no database),
// so that a big submission does not hold up the leases meanwhile. Group commit:
// the worker takes everything queued (up to max_batch requests) and handles it as one Store::batch,
// one transaction and one fsync for all; replies, grants and revocations are held back until that
// transaction committed: a client that got a SubmissionReply knows its queue is durable, a worker
// that got a grant knows the lease is. Under load a batch is what arrived during the previous
// commit, so the fsync cost is shared by more requests as the rate grows.
//
//   kSubmissions     QueueSubmission -> Store::prepare (second thread), Store::submit_part (in
//                    parts of submit_part_jobs jobs, one per batch) -> kSubmissionReplies after the
//                    last part (same request_id; a repeated request_id gets the original queue id and
//                    creates nothing)
//   kControlRequests ControlRequest verb "status" (target: a queue id or empty), "cancel", "retry"
//                    (target: a queue or job id) -> kControlReplies; unknown verbs get ok = false
//   kLeaseRequests   LeaseRequest from a learner (or evaluator) -> up to `slots` Store::grant calls
//                    -> one LeaseGrant per job, with the song, clip, seed, the job's targets in
//                    `config` (a dagger job's also its expert, job_config) and the checkpoint version
//                    to resume from.
//                    LeaseRequest from an actor (a collector) -> a LeaseGrant (its role) naming the
//                    running specialist (dagger) job with the fewest actors (collectors); nothing
//                    while no such job runs (they ask again). An actor never feeds a dagger job, a
//                    collector never a specialist.
//   kHeartbeats      Heartbeat -> Store::renew + Store::progress per learner lease; actor and
//                    collector slots renewed in memory. A lease that is not held is answered on kLeaseRevocations.
//   kJobResults      JobResult -> Store::progress and Store::finish
//
// Actors and collectors. A specialist job is one learner plus the actors the scheduler points at it;
// a dagger job one (student) learner plus collectors. Their assignments live in memory (they are
// stateless): each sweep drops those silent for a lease period, moves those of jobs that stopped
// running to running jobs of the same kind, and evens the rest out over them (counts differ by at
// most one) by sending the moved worker a new grant. After a restart the assignments are rebuilt
// from their heartbeats.
//
// Collection after training. A queue submitted with `collect` has a dagger job per specialist,
// depending on it; the Store releases it when the specialist succeeds with a best F1 at or above the
// queue's dagger.min_expert_f1 and skips it otherwise (store.h). Its grant names the expert.
//
// Restarts. On start a submission left half stored (staged) is discarded: it was never answered, so
// its client sends it again. Every lease still held in the database is extended to now + lease_s
// (Store::extend_leases), so learners that kept running while the scheduler was down keep their jobs
// when they heartbeat again: no job is re-granted (and so run twice) because of a scheduler outage.
//
// Bad input (a failed validation, an unknown lease or job) is answered with an error reply where the
// request has a reply topic, and otherwise logged (rate-limited) and counted; it never stops the
// daemon.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "common/dds/bus.h"
#include "common/scheduling/client.h"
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
  uint32_t max_actors_per_job = 0;         // 0: no cap (actors are spread evenly over running jobs)
  // Most requests handled in one transaction (group commit). 1: every Store call commits alone (one
  // fsync each). Larger batches share an fsync among more requests but hold their replies longer.
  uint32_t max_batch = 256;
  // Jobs of a submission stored per batch (Store::submit_part): a big queue is stored in parts
  // between which leases are granted; it becomes visible, atomically, with its last part.
  uint32_t submit_part_jobs = 256;
};

// A worker the scheduler heard from recently (heartbeats), for `pianola status`.
struct FleetMember {
  std::string worker_id;
  WorkerRole role = WorkerRole::kLearner;
  std::string host;
  double last_seen_unix_s = 0;
  std::vector<std::string> job_ids;  // jobs it works on
};

// Opens the store, creates the DDS entities and serves until `shutdown` is requested. Returns OK
// after an orderly shutdown, or the Status of a failure to open the store or create an entity.
Status run_scheduler(Bus& bus, const SchedulerOptions& options, ShutdownSignal& shutdown);

// The status body the daemon sends for verb "status" (exposed for tests and tools): JSON with
// "queues" (id, request_id, client, priority, collect, counts by state), "jobs" (with the actors and
// collectors feeding each, the job it depends on, and the reason in last_error: a skipped dagger
// job's says why), "fleet" (workers heard from) and "text" (a human table; its ACTORS column counts
// a dagger job's collectors, its F1 column is a dagger job's student's best evaluation F1).
// A running job's update-to-data ratio, from its learner's latest InsertCredit.
struct JobRatio {
  float achieved = 0, target = 0;
  bool held = false;
};
Result<std::string> status_json(Store& store, const std::string& queue_id, const std::vector<FleetMember>& fleet = {},
                                const std::map<std::string, JobRatio>& ratios = {});

// The LeaseGrant::config lines of a job: its target F1 and step budget; for a dagger job also
// dagger.expert_job (the job it depends on), learner.algorithm = bc and the dagger.* keys of
// `queue_config` (its queue's config), which the learner applies over its own config.
std::string job_config(const JobRecord& job, const std::map<std::string, std::string>& queue_config = {});

// A 64-bit seed derived from a job id (FNV-1a), stable across runs and processes.
uint64_t job_seed(const std::string& job_id);

}  // namespace pianola::scheduler
