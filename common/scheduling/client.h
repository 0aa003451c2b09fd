// The scheduler's clients: what `pianola submit/status/cancel/retry`, `pianola up` and the workers
// (learners, actors, collectors) use to talk to `pianola scheduler` over DDS. No SQLite here (floor 0:
// every room can reach it); everything goes through the topics in common/dds/topics.h (see
// scheduler/daemon.h for what the daemon does with them).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "common/dds/bus.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola::scheduler {

// Sends `submission` and waits for its SubmissionReply, re-sending every 2 s (the scheduler is
// idempotent on request ids). kTimeout when no scheduler matched or no reply came within timeout_s
// (the message says how to resend).
Result<SubmissionReply> submit_queue(Bus& bus, const QueueSubmission& submission, double timeout_s);

// Sends `request` (status, cancel, retry: all safe to repeat) and waits for its ControlReply the
// same way.
Result<ControlReply> control_request(Bus& bus, const ControlRequest& request, double timeout_s);

// Reading a status body (the daemon's status_json, see daemon.h; parsed with nlohmann-json): the
// human table in its "text" field (the whole body when it is not JSON or has none) ...
std::string status_text(const std::string& body);
// ... and the value of the first member named `key` that is an unsigned number, in document order
// (the first queue's count of a state when the status was asked for one queue), or nullopt.
std::optional<uint64_t> status_number(const std::string& body, const std::string& key);

// A request id unique enough for one client: "<prefix>-<64 random bits in hex>".
std::string random_request_id(const std::string& prefix);

// Keys of LeaseGrant::config ("key = value" lines) for a learner, written by the daemon.
inline constexpr std::string_view kJobTargetF1Key = "job.target_f1";      // 0: budget only
inline constexpr std::string_view kJobStepBudgetKey = "job.step_budget";  // env steps
// A dagger job's grant also carries config keys for the learner to run it with, over its own
// config: dagger.expert_job (the specialist it depends on), learner.algorithm = bc, and the
// queue's dagger.* keys. They are the grant's only other prefixes.
inline constexpr std::string_view kGrantDaggerPrefix = "dagger.";
inline constexpr std::string_view kGrantLearnerPrefix = "learner.";

// What a job's grant asks of a learner (parsed from LeaseGrant::config).
struct JobTargets {
  double target_f1 = 0;      // 0: the budget only
  uint64_t step_budget = 0;  // env steps
};
// kInvalidArgument naming the key when a line is malformed, a value out of range, or a key is
// neither a job.* key nor one of the prefixes above.
Result<JobTargets> job_targets(const LeaseGrant& grant);
// The grant's dagger.* and learner.* keys: what the learner merges over its own config (the grant
// wins). Empty for a specialist job.
Result<std::map<std::string, std::string>> grant_overrides(const LeaseGrant& grant);

// Actors and collectors: stateless workers the scheduler points at running jobs (actors at
// specialist jobs, collectors at dagger jobs). Their leases live in the scheduler's memory, they
// send no JobResult, and a new grant replaces the one they hold.
inline bool feeds_jobs(WorkerRole role) { return role == WorkerRole::kActor || role == WorkerRole::kCollector; }
// The kind of job such a worker feeds.
inline JobKind fed_kind(WorkerRole role) {
  return role == WorkerRole::kCollector ? JobKind::kDagger : JobKind::kSpecialist;
}

// A worker's side of the lease topics: it writes requests, heartbeats and results, and hears the
// grants and revocations addressed to it, i.e. whose worker_id `mine` accepts (one worker's id, or
// the many virtual workers of one benchmark process). Callbacks run on a DDS thread.
struct LeaseEndpoints {
  Publisher<LeaseRequest> requests;
  Publisher<Heartbeat> heartbeats;
  Publisher<JobResult> results;
  Subscription grants, revocations;
};
Result<LeaseEndpoints> open_lease_endpoints(Bus& bus, const std::function<bool(const std::string&)>& mine,
                                            std::function<void(const LeaseGrant&)> on_grant,
                                            std::function<void(const LeaseRevocation&)> on_revocation);

// The lease protocol's messages and rules as a worker writes and reads them: LeaseClient is made of
// these, and so are the virtual workers of `pianola bench scheduler` (many workers in one process,
// over one LeaseEndpoints), so that both speak one protocol.
//
// A request for one slot, the worker's `seq`-th: request_id "<worker_id>#<seq>" (a grant echoes it).
LeaseRequest make_lease_request(const std::string& worker_id, WorkerRole role, const std::vector<JobKind>& kinds,
                                const std::string& host, uint64_t seq);
// The `seq` of a request id that make_lease_request wrote, nullopt for any other.
std::optional<uint64_t> lease_request_seq(const std::string& request_id);
// A heartbeat stamped with unix_now(), carrying `lease` (nullptr: none held).
Heartbeat make_heartbeat(const std::string& worker_id, WorkerRole role, const std::string& host,
                         const LeaseProgress* lease);
// The result of a lease; a final_f1 that is not finite is sent as 0.
JobResult make_job_result(const std::string& worker_id, const std::string& lease_id, const std::string& job_id,
                          JobOutcome outcome, const std::string& reason, float final_f1, uint64_t env_steps,
                          uint64_t checkpoint_version);
// Whether `r` revokes the lease `lease_id` of job `job_id`: it names that lease, or no lease and
// that job.
bool revokes(const LeaseRevocation& r, const std::string& lease_id, const std::string& job_id);
// The reason a learner sends with an extra grant it gives back (OUTCOME_RELEASED).
inline constexpr std::string_view kExtraGrantReason = "an extra grant: the worker holds a lease already";

struct LeaseClientOptions {
  std::string worker_id;  // unique on the domain, e.g. "learner@host:pid"
  WorkerRole role = WorkerRole::kLearner;
  std::vector<JobKind> kinds;    // kinds it accepts (empty: any)
  std::string host;              // for `pianola status`
  double request_every_s = 1.0;  // how often acquire() asks while nothing is granted
  double heartbeat_every_s = 0;  // 0: a third of the granted lease timeout (2 s while idle)
};

// One worker's side of the lease protocol. Holds at most one lease at a time.
//
//   acquire()  sends LeaseRequests until a grant addressed to this worker arrives.
//   report()   sets the progress that the heartbeat thread sends with the lease (learners).
//   lost()     true once the scheduler revoked the lease (a heartbeat named a lease it does not hold:
//              expired during a partition, cancelled) or, for actors and collectors, replaced it with a grant for
//              another job (rebalancing). The worker stops that job; acquire() then returns the
//              replacement at once, if any.
//   finish()   ends the lease with a JobResult (learners), or just drops it (actors, collectors).
//
// A heartbeat (with the lease's progress, or none while idle) goes out every heartbeat period from
// a thread of its own, so a worker busy in a long update still renews its lease. A learner that
// receives a second grant while it holds one (two of its requests were both answered) gives the
// extra one back at once (OUTCOME_RELEASED).
class LeaseClient {
 public:
  static Result<std::unique_ptr<LeaseClient>> create(Bus& bus, const LeaseClientOptions& options);
  ~LeaseClient();
  LeaseClient(const LeaseClient&) = delete;
  LeaseClient& operator=(const LeaseClient&) = delete;

  // Blocks until a grant arrives (it becomes the current lease) or stop() returns true (nullopt).
  std::optional<LeaseGrant> acquire(const std::function<bool()>& stop);
  void report(uint64_t env_steps, float best_f1, uint64_t checkpoint_version);
  bool lost() const;
  // Ends the current lease. Learners send a JobResult (waiting up to 10 s for the scheduler to
  // match, so that a result is not written into the void); actors only forget the lease.
  Status finish(JobOutcome outcome, const std::string& reason, float final_f1, uint64_t env_steps,
                uint64_t checkpoint_version);
  // Forgets the current lease without a result (after lost()).
  void drop();

  const LeaseClientOptions& options() const { return options_; }

 private:
  LeaseClient(Bus& bus, LeaseClientOptions options);
  Status start();
  void on_grant(const LeaseGrant& g);
  void on_revocation(const LeaseRevocation& r);
  void heartbeat_loop();
  Status send_result(const LeaseGrant& lease, JobOutcome outcome, const std::string& reason, float f1,
                     uint64_t env_steps, uint64_t checkpoint_version);

  Bus& bus_;
  const LeaseClientOptions options_;
  LeaseEndpoints lease_;
  std::thread heartbeat_thread_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::optional<LeaseGrant> current_;  // guarded by mu_
  std::deque<LeaseGrant> pending_;     // grants not yet taken by acquire(); guarded by mu_
  std::vector<LeaseGrant> extras_;     // learners: grants to give back; guarded by mu_
  LeaseProgress progress_;             // guarded by mu_
  bool lost_ = false;                  // guarded by mu_
  bool stopping_ = false;              // guarded by mu_
  uint64_t requests_sent_ = 0;
};

}  // namespace pianola::scheduler
