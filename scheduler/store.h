// The scheduler's durable state: queues, songs, clips turned into jobs, and the leases on them, in
// one SQLite database (WAL journal; every mutation one transaction, or a savepoint in one batch).
//
// A job moves queued -> leased -> succeeded, or back to queued (a failure below max_attempts, an
// expired lease), or to failed (max_attempts failures), below_target or cancelled. A job is runnable
// when it is queued and the job it depends on (if any) has succeeded. A dependent never runs on a
// bad dependency: when its dependency ends below_target, failed, cancelled or skipped, it ends
// `skipped` with the reason; a dagger job is also skipped when its expert (the specialist it depends
// on) succeeded with a best F1 below its queue's dagger.min_expert_f1 (default 0.75,
// common/dagger_config.h). This happens in the transaction that ends the dependency (and is checked
// again at grant). grant() hands out the best runnable job:
// highest priority first, then the queue that was granted least recently (round-robin fairness
// between queues), then the oldest job. Each grant is one BEGIN IMMEDIATE transaction (or part of
// one batch, which holds the write lock from its start), so any number of Store objects (threads or
// processes) on one file never hand out one job twice.
//
// Durability: every successful call that changes state has committed before it returns, except
// inside batch() (below), where it has committed once batch() returned OK. With Synchronous::kFull
// (the default) a commit survives power loss; with kNormal it survives a killed process (kill -9)
// but the last commits may be lost on power loss or an OS crash.
//
// Batches (group commit): a commit with kFull costs one fsync, which bounds a Store to the disk's
// fsyncs/s when every call commits alone. batch(body) runs body's calls in one transaction instead:
// each call is a savepoint, so a call that fails undoes only its own changes and returns its error
// as it would alone, and all the successful ones commit together, one fsync for all. The daemon
// handles every request queued while the previous batch committed as one batch, and answers them
// only after batch() returned: a grant or a reply is still durable before anyone sees it.
//
// Times are seconds since the Unix epoch (double), passed in by the caller so that tests and the
// daemon control the clock; the store never reads the clock itself.
//
// Errors: every SQLite failure is returned as a Status naming the database path and the operation
// (kInternal, kCorrupt for a file that is not a valid database, kUnavailable when the database
// stayed locked past busy_timeout_ms). Unknown ids give kNotFound, calls that do not fit a job's
// state give kInvalidArgument.
//
// Thread safety: a Store is NOT thread-safe; use one Store per thread (each has its own connection).
// Several Stores on one file, in one or several processes, are safe.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola::scheduler {

// The schema version this binary creates and migrates to (see the migration list in store.cpp).
inline constexpr int kSchemaVersion = 4;

// Job states as stored (the `state` column and JobRecord::state).
inline constexpr const char* kQueued = "queued";
inline constexpr const char* kLeased = "leased";
inline constexpr const char* kSucceeded = "succeeded";
inline constexpr const char* kFailed = "failed";
inline constexpr const char* kCancelled = "cancelled";
// Finished without succeeding: the budget is spent below the target F1 (JobOutcome::kBelowTarget).
// Its checkpoint is kept; retry() queues it again with a fresh budget on top of what it spent.
inline constexpr const char* kBelowTarget = "below_target";
// Never ran and never will as it is: its dependency ended without succeeding, or (a dagger job) its
// expert's best F1 is below the floor. The reason is its last_error. retry() of the dependency
// queues it again (waiting for the dependency); it is not retried by itself.
inline constexpr const char* kSkipped = "skipped";

// SQLite's `PRAGMA synchronous` in WAL mode (see the durability note above).
enum class Synchronous { kNormal, kFull };

// How a Store opens its database. Plain struct, documented defaults.
struct StoreOptions {
  Synchronous synchronous = Synchronous::kFull;
  int busy_timeout_ms = 10000;  // how long a call waits for another connection's write lock
  uint32_t max_attempts = 3;    // failures (finish with kFailed) before a job is marked failed
};

// One job as stored.
struct JobRecord {
  std::string job_id;    // "<queue_id>-<n>", n counting from 0 in submission order
  std::string queue_id;  // the queue it belongs to
  JobKind kind = JobKind::kSpecialist;
  int32_t priority = 0;  // higher is granted first
  std::string song_id;   // the song (of this queue) it trains on
  uint32_t clip_index = 0;
  uint32_t clip_start_step = 0;     // control steps into the song
  uint32_t clip_num_steps = 0;      // <= 550
  std::string state;                // kQueued, kLeased, kSucceeded, kBelowTarget, kFailed, kCancelled, kSkipped
  std::string depends_on;           // job id that must succeed first; empty for none
  uint32_t attempts = 0;            // failures reported by finish() since the last retry()
  uint32_t expirations = 0;         // leases that expired (do not count as attempts)
  std::string last_error;           // the latest failure or expiry reason
  std::vector<std::string> errors;  // every failure and expiry reason, oldest first
  uint64_t checkpoint_version = 0;  // latest checkpoint reported (0: none); a new lease resumes it
  float best_f1 = 0.0f;             // best evaluation F1 reported
  uint64_t env_steps = 0;           // environment steps reported so far
  std::string lease_id;             // current lease while leased, else empty
  std::string worker_id;            // holder of the current lease, else empty
  double lease_expires_unix_s = 0;  // while leased
  uint64_t leases = 0;              // how many times it was granted
  float target_f1 = 0.0f;           // success criterion: F1 to reach ...
  uint64_t step_budget = 0;         // ... or environment steps to spend
};

// What submit() did.
struct SubmitResult {
  std::string queue_id;
  uint32_t songs_accepted = 0;
  uint32_t jobs_created = 0;
  std::vector<SongRejection> rejected;  // songs that could not be turned into clips, with reasons
  bool duplicate = false;               // the request_id was seen before: the original ids and counts, nothing new
};

// A submission with its songs cut into clips (Store::prepare), ready for Store::submit.
struct PreparedSubmission {
  struct SongClips {
    size_t song = 0;  // index into submission.songs
    uint32_t num_steps = 0;
    std::vector<Clip> clips;
  };
  QueueSubmission submission;
  std::vector<SongClips> accepted;      // songs that split, in submission order
  std::vector<SongRejection> rejected;  // songs that did not, with the reason
};

// How far Store::submit_part got with a submission.
struct StagedSubmission {
  std::string queue_id;      // allocated by the first part
  uint32_t jobs_stored = 0;  // jobs stored by the parts so far
};

// An extra job added to an existing queue (a dagger or eval job after a specialist, for example).
struct NewJob {
  std::string queue_id;
  JobKind kind = JobKind::kDagger;
  int32_t priority = 0;
  std::string song_id;      // a song of that queue
  uint32_t clip_index = 0;  // a clip of that song
  std::string depends_on;   // an existing job id, or empty
  float target_f1 = 0.0f;
  uint64_t step_budget = 0;
};

// A job under lease (Store::leased_jobs).
struct LeasedJob {
  std::string job_id;
  JobKind kind = JobKind::kSpecialist;
  std::string lease_id;
  std::string worker_id;
};

// Jobs per state of one queue, for `pianola status`.
struct QueueCounts {
  std::string queue_id;
  std::string request_id;
  std::string client;
  int32_t priority = 0;
  uint32_t queued = 0, leased = 0, succeeded = 0, failed = 0, cancelled = 0, below_target = 0, skipped = 0;
  bool collect = false;  // the queue asked for a dagger job after each specialist
};

class Store {
 public:
  // Opens (creating if absent) the database at `path`: WAL, busy timeout, foreign keys, then creates
  // or migrates the schema to kSchemaVersion in one transaction. Fails naming the path on a file that
  // is not an SQLite database (kCorrupt), a database whose schema version is newer than this binary
  // knows (kInvalidArgument: upgrade pianola), or a path that cannot be opened.
  static Result<std::unique_ptr<Store>> open(const std::string& path, const StoreOptions& options = {});

  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // The schema version of the open database (kSchemaVersion once open() returned).
  int schema_version() const { return schema_version_; }
  const std::string& path() const { return path_; }

  // Runs `body`, whose calls of this Store (any of them, reads too) then share one write transaction
  // (BEGIN IMMEDIATE ... COMMIT; each call a savepoint in it), committed when body returns OK: one
  // fsync for all of them. Returns body's error (everything of the batch rolled back, the calls
  // that returned OK included), or the commit's; OK means every call that returned OK is durable.
  // Results of calls inside body must not be acted on outside the process (replies sent, files
  // written) before batch() returned OK. If SQLite rolls the transaction back itself (a full disk,
  // an I/O error), every later call in body fails with kInternal and batch() reports it. The write
  // lock is held for the whole batch: other Stores on the file wait (busy_timeout_ms), so keep
  // batches short. Batches do not nest (kInvalidArgument).
  Status batch(const std::function<Status()>& body);

  // Stores a queue, its songs and one job of kind s.kind per 550-step clip, all in one transaction,
  // at `now_unix_s`. Songs that cannot be split (no notes, bad times, ...) are rejected with a reason
  // and the rest accepted. With s.collect (specialist queues only) every clip also gets a dagger job
  // that depends on the clip's specialist: jobs <queue>-0 .. -(N-1) are the N specialists, in clip
  // order, and <queue>-N .. -(2N-1) their dagger jobs in the same order (target_f1 0: its targets are
  // the dagger.* keys; step budget dagger.max_trajectories x the clip's steps, a backstop behind the
  // trajectory budget). s.config holds the queue's dagger.* keys ("key = value" lines, checked by
  // DaggerConfig; no dagger.expert_job: the scheduler names each job's expert) and needs s.collect.
  // A queue of kind dagger is refused: a dagger job needs its expert (use collect).
  // Idempotent on s.request_id: a repeat returns the original queue id and counts with duplicate =
  // true and inserts nothing (the payload is not compared). Fails (kInvalidArgument) on an empty
  // request_id, no songs, an empty or repeated song_id, or when every song is rejected (nothing is
  // stored then).
  Result<SubmitResult> submit(const QueueSubmission& s, double now_unix_s = 0);
  // The same in two halves: prepare() cuts the songs into clips (CPU work, tens of milliseconds for
  // thousands of clips; no database, so any thread may run it while this Store serves other calls),
  // and submit(prepared) validates and stores exactly as submit(s) does.
  static PreparedSubmission prepare(QueueSubmission s);
  Result<SubmitResult> submit(const PreparedSubmission& p, double now_unix_s = 0);
  // The same stored in parts of at most max_jobs (> 0) jobs, one call (one transaction) each, so
  // that a caller serving other requests meanwhile never waits for thousands of inserts at once:
  // call it with the same `p` and `progress` (empty at first) until it returns the SubmitResult
  // (nullopt: more parts to go). The queue is staged until its last part: no other call (grant,
  // jobs, queue_counts, cancel, ...) sees it or its jobs before, and the last part publishes it
  // atomically. The first part validates and handles repeats as submit() does; a repeat of a
  // request id whose queue is still staged gets kUnavailable (the first copy's result answers it).
  // A sequence that is not finished (the process died, a part failed) leaves a staged queue: see
  // discard_staged().
  Result<std::optional<SubmitResult>> submit_part(const PreparedSubmission& p, StagedSubmission& progress,
                                                  uint32_t max_jobs, double now_unix_s = 0);
  // Deletes every staged queue (the remains of unfinished submit_part sequences; their clients
  // never got a reply and send them again) and returns how many. Only for the one process that
  // stores submissions in parts, when none is in progress: the daemon calls it on start.
  Result<int> discard_staged();

  // Adds one job to an existing queue (kNotFound for an unknown queue, song, clip or dependency).
  // A job whose dependency has already ended is settled at once (skipped, see above).
  Result<JobRecord> add_job(const NewJob& j);

  // Grants the best runnable job whose kind is in `kinds` (empty: any kind) to `worker_id` for
  // `lease_s` seconds from `now_unix_s`, or nullopt when none is runnable. The returned record is
  // the job as leased (lease_id, worker_id, expiry; checkpoint_version to resume from).
  Result<std::optional<JobRecord>> grant(const std::string& worker_id, const std::vector<JobKind>& kinds,
                                         double now_unix_s, double lease_s);

  // Heartbeat: the lease now expires at now_unix_s + lease_s. kNotFound when the lease is not held
  // (unknown, finished, cancelled, or already past its expiry at now_unix_s).
  Status renew(const std::string& lease_id, double now_unix_s, double lease_s);

  // Records progress under a held lease: env_steps as given (cumulative), best_f1 and
  // checkpoint_version only ever increase. kNotFound when the lease is not held.
  Status progress(const std::string& lease_id, uint64_t env_steps, float best_f1, uint64_t checkpoint_version);

  // Ends a held lease. kSucceeded: the job succeeded. kFailed: attempts + 1 and the reason kept; the
  // job is queued again (resuming its checkpoint) or, at max_attempts, failed. kCancelled: the job
  // is cancelled. kReleased: the worker gave it back unfinished; it is queued again (resuming its
  // checkpoint) with no attempt counted. kBelowTarget: the budget was spent below the target F1;
  // the job ends in kBelowTarget (not succeeded). A job that ends (every outcome but a failure below
  // max_attempts and kReleased) settles its queued dependents in the same transaction: skipped unless
  // it succeeded (and, for dagger dependents, with a best F1 at or above the floor). kNotFound when
  // the lease is not held.
  Status finish(const std::string& lease_id, JobOutcome outcome, const std::string& reason);

  // Puts every lease that expired at or before now_unix_s back in the queue (keeping its
  // checkpoint_version, counting an expiration, keeping the reason). Returns how many.
  Result<int> expire(double now_unix_s);

  // Moves the expiry of every held lease that would expire before `until_unix_s` to that time, and
  // returns how many. The daemon calls it on start with now + lease_s: a scheduler that was down
  // longer than a lease does not expire the leases of workers that kept running meanwhile; they get
  // one lease period to heartbeat again.
  Result<int> extend_leases(double until_unix_s);

  // Every job under lease, in submission order (cheap: no songs, no errors).
  Result<std::vector<LeasedJob>> leased_jobs();

  // Cancels a queue (all its queued and leased jobs) or one queued or leased job; a cancelled
  // lease is no longer held. kNotFound for an unknown id, kInvalidArgument for a finished job.
  Status cancel(const std::string& queue_or_job_id);

  // Puts a failed, cancelled or below-target job (or all of them in a queue) back in the queue with
  // attempts reset to 0 (errors are kept); a below-target job's step budget becomes its env steps
  // plus its queue's step budget. The jobs skipped because of them (transitively) are queued again
  // too, waiting for them. kNotFound for an unknown id, kInvalidArgument for a job in another state
  // (a skipped job: retry its dependency).
  Status retry(const std::string& queue_or_job_id);

  // All jobs, or those of one queue, in submission order.
  Result<std::vector<JobRecord>> jobs(const std::string& queue_id = "");
  // One job (kNotFound if unknown).
  Result<JobRecord> job(const std::string& job_id);
  // A song of a queue, exactly as submitted (kNotFound if unknown, kCorrupt if the stored copy
  // does not decode).
  Result<Song> song(const std::string& queue_id, const std::string& song_id);
  // Job counts by state for every queue, in submission order.
  Result<std::vector<QueueCounts>> queue_counts();
  // A queue's config as submitted (QueueSubmission::config: its dagger.* keys, "key = value" lines;
  // empty for none). kNotFound for an unknown queue.
  Result<std::string> queue_config(const std::string& queue_id);

 private:
  struct Impl;
  Store(std::string path, StoreOptions options);

  std::string path_;
  StoreOptions options_;
  int schema_version_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pianola::scheduler
