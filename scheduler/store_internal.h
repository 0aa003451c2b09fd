// The store's private parts, shared by its source files (store_*.cpp); scheduler/store.h is the
// one public header. Not for other rooms, tools or tests: nothing here is a promise.
//
//   store_schema.cpp   the migrations (schema versions 1..kSchemaVersion)
//   store_songs.cpp    the song blob (encode_song / decode_song)
//   store_db.cpp       the connection: errors, cached statements, transactions, batches, helpers
//   store_open.cpp     Store::open: connection, pragmas, migration
//   store_submit.cpp   submissions (prepare, submit, submit_part, discard_staged) and add_job
//   store_leases.cpp   grant, renew, progress, finish, expire, extend_leases, leased_jobs
//   store_control.cpp  the operator commands cancel and retry
//   store_reads.cpp    jobs, job, song, queue_counts
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <sqlite3.h>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "common/dagger_config.h"
#include "common/status.h"
#include "scheduler/store.h"

namespace pianola::scheduler::store_internal {

// ---- schema (store_schema.cpp) ------------------------------------------------------------------

// Entry i brings a database from version i to version i + 1 (see store_schema.cpp).
struct Migration {
  int version;
  const char* sql;
};
// Every migration, in order: kSchemaVersion of them.
std::span<const Migration> migrations();

// The jobs every call but submit_part sees: those of queues not being stored in parts.
inline constexpr const char* kVisibleJob = "queue_id IN (SELECT queue_id FROM queues WHERE staged = 0)";

// The columns Conn::read_job reads, in its order.
inline constexpr const char* kJobColumns =
    "job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, state, "
    "COALESCE(depends_on, ''), attempts, expirations, last_error, checkpoint_version, best_f1, env_steps, "
    "COALESCE(lease_id, ''), worker_id, lease_expires_unix_s, leases, target_f1, step_budget";

// ---- song blob (store_songs.cpp) ----------------------------------------------------------------

// The whole Song as the songs.data column stores it.
std::string encode_song(const Song& s);
// nullopt when `data` is not a blob that encode_song() wrote.
std::optional<Song> decode_song(std::string_view data);

// ---- SQLite RAII --------------------------------------------------------------------------------

struct DbDeleter {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
struct StmtDeleter {
  void operator()(sqlite3_stmt* s) const { sqlite3_finalize(s); }
};
using DbPtr = std::unique_ptr<sqlite3, DbDeleter>;
using StmtPtr = std::unique_ptr<sqlite3_stmt, StmtDeleter>;

// ---- the connection, its cached statements, and small helpers (store_db.cpp) --------------------

struct Conn {
  std::string path;
  DbPtr db;
  std::unordered_map<std::string, StmtPtr> statements;  // keyed by SQL text, prepared on first use

  // An SQLite failure as a Status naming the path and `op`.
  Status error(int rc, std::string_view op) const;
  // Runs `sql` (any number of statements, no parameters).
  Status exec(const char* sql, std::string_view op);

  // One use of a cached statement: binds, steps, reads columns, and resets the statement when done.
  class Query {
   public:
    Query(Conn& impl, sqlite3_stmt* s, std::string_view op) : impl_(impl), s_(s), op_(op) {}
    ~Query() {
      if (s_ != nullptr) {
        sqlite3_reset(s_);
        sqlite3_clear_bindings(s_);
      }
    }
    Query(const Query&) = delete;
    Query& operator=(const Query&) = delete;

    Query& bind(int i, int64_t v) { return check(sqlite3_bind_int64(s_, i, v)); }
    Query& bind(int i, uint64_t v) { return bind(i, static_cast<int64_t>(v)); }
    Query& bind(int i, int32_t v) { return bind(i, static_cast<int64_t>(v)); }
    Query& bind(int i, uint32_t v) { return bind(i, static_cast<int64_t>(v)); }
    Query& bind(int i, double v) { return check(sqlite3_bind_double(s_, i, v)); }
    Query& bind(int i, float v) { return bind(i, static_cast<double>(v)); }
    Query& bind(int i, std::string_view v) {
      return check(sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    }
    Query& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
    Query& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
    Query& bind_blob(int i, std::string_view v) {
      return check(sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    }
    Query& bind_null(int i) { return check(sqlite3_bind_null(s_, i)); }

    // True with a row to read, false when done.
    Result<bool> step() {
      if (!bind_status_.ok()) return bind_status_;
      int rc = sqlite3_step(s_);
      if (rc == SQLITE_ROW) return true;
      if (rc == SQLITE_DONE) return false;
      return impl_.error(rc, op_);
    }
    // Steps a statement that returns no rows.
    Status run() {
      Result<bool> r = step();
      return r.ok() ? Status{} : r.status();
    }
    int changes() const { return sqlite3_changes(impl_.db.get()); }

    int64_t i64(int c) const { return sqlite3_column_int64(s_, c); }
    uint64_t u64(int c) const { return static_cast<uint64_t>(i64(c)); }
    uint32_t u32(int c) const { return static_cast<uint32_t>(i64(c)); }
    int32_t i32(int c) const { return static_cast<int32_t>(i64(c)); }
    double f64(int c) const { return sqlite3_column_double(s_, c); }
    float f32(int c) const { return static_cast<float>(f64(c)); }
    bool is_null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }
    std::string text(int c) const {
      const auto* p = sqlite3_column_text(s_, c);
      return p ? std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(s_, c)))
               : std::string();
    }
    std::string blob(int c) const {
      const void* p = sqlite3_column_blob(s_, c);
      return p ? std::string(static_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(s_, c)))
               : std::string();
    }

   private:
    Query& check(int rc) {
      if (rc != SQLITE_OK && bind_status_.ok()) bind_status_ = impl_.error(rc, std::string(op_) + " (bind)");
      return *this;
    }
    Conn& impl_;
    sqlite3_stmt* s_;
    std::string_view op_;
    Status bind_status_;
  };

  // The cached statement for `sql`, prepared (persistent) on first use.
  Result<sqlite3_stmt*> prepare(const std::string& sql, std::string_view op);

  // True while Store::batch runs: every Transaction is then a savepoint inside the batch's
  // transaction, and nothing is committed until the batch commits.
  bool in_batch = false;

  // kInternal when a batch's transaction is gone: SQLite rolls a whole transaction back on some
  // errors (a full disk, I/O errors, out of memory). Without this check the calls after such an
  // error would commit one by one in autocommit mode, and the batch, which reports the loss, would
  // be replayed on top of them.
  Status check_batch(std::string_view op) const;

  // BEGIN IMMEDIATE (or a deferred BEGIN for reads) ... COMMIT; rolls back unless commit()
  // succeeded. Inside a batch it is SAVEPOINT ... RELEASE instead: a call that fails undoes its own
  // changes only, and its successful changes commit with the batch.
  class Transaction {
   public:
    enum class Mode { kWrite, kRead };
    explicit Transaction(Conn& impl, Mode mode = Mode::kWrite) : impl_(impl), mode_(mode) {}
    ~Transaction();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    Status begin(std::string_view op);
    Status commit(std::string_view op);

   private:
    Conn& impl_;
    const Mode mode_;
    bool open_ = false;
    bool savepoint_ = false;
  };

  // A JobRecord from the kJobColumns of a row, starting at column c0 (errors not loaded).
  static JobRecord read_job(const Query& q, int c0 = 0);
  // Reads j's errors (job_errors, oldest first) into j.errors.
  Status load_errors(JobRecord& j);
  // The jobs selected by `where` (a clause over jobs with ?1 bound to `arg` when non-empty).
  Result<std::vector<JobRecord>> select_jobs(const std::string& where, const std::string* arg, std::string_view op);
  // Appends a reason to a job's errors.
  Status add_error(const std::string& job_id, const std::string& reason, std::string_view op);
  // Runs a statement that changes rows keyed by one text argument; returns sqlite3_changes().
  Result<int> change(const std::string& sql, const std::string& arg, std::string_view op);
  // The state of one job, nullopt if there is no such job.
  Result<std::optional<std::string>> job_state(const std::string& job_id, std::string_view op);
  // Whether a published (not staged) queue of that id exists.
  Result<bool> queue_exists(const std::string& queue_id, std::string_view op);
  // Settles the queued dependents of `job_id` (see store.h): none while it is queued or leased; all
  // of them skipped, with the reason, when it ended without succeeding; its dagger dependents
  // skipped when it succeeded with a best F1 below their queue's dagger.min_expert_f1. Skipped
  // jobs settle their own dependents in turn. Returns how many were skipped.
  Result<int> settle_dependents(const std::string& job_id, std::string_view op);
};

// The dagger settings of a queue's config (QueueSubmission::config), kCorrupt naming the queue when
// the stored text does not parse (it was checked at submission).
Result<DaggerConfig> queue_dagger_config(const std::string& config, const std::string& queue_id);

using Query = Conn::Query;
using Transaction = Conn::Transaction;

}  // namespace pianola::scheduler::store_internal

namespace pianola::scheduler {

struct Store::Impl : store_internal::Conn {};

}  // namespace pianola::scheduler
