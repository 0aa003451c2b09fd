#include "scheduler/store.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <set>
#include <sqlite3.h>
#include <string_view>
#include <unordered_map>
#include <utility>

#include "common/music/trajectory.h"

namespace pianola::scheduler {
namespace {

// ---- schema ------------------------------------------------------------------------------------

// The migrations, in order: entry i brings a database from version i to version i + 1. A change to
// the schema is a new entry at the end (never an edit of an old one) and kSchemaVersion + 1.
struct Migration {
  int version;
  const char* sql;
};
constexpr Migration kMigrations[] = {
    {1, R"sql(
CREATE TABLE queues (
  seq INTEGER PRIMARY KEY,
  queue_id TEXT NOT NULL UNIQUE,
  request_id TEXT NOT NULL UNIQUE,
  client TEXT NOT NULL,
  kind INTEGER NOT NULL,
  priority INTEGER NOT NULL,
  target_f1 REAL NOT NULL,
  step_budget INTEGER NOT NULL,
  songs_accepted INTEGER NOT NULL,
  jobs_created INTEGER NOT NULL,
  created_unix_s REAL NOT NULL,
  last_granted INTEGER NOT NULL DEFAULT 0  -- grant counter value of this queue's latest grant
);
CREATE INDEX queues_by_last_granted ON queues(last_granted);
CREATE TABLE rejections (
  queue_id TEXT NOT NULL REFERENCES queues(queue_id),
  source TEXT NOT NULL,
  reason TEXT NOT NULL
);
CREATE INDEX rejections_by_queue ON rejections(queue_id);
CREATE TABLE songs (
  queue_id TEXT NOT NULL REFERENCES queues(queue_id),
  song_id TEXT NOT NULL,
  title TEXT NOT NULL,
  source TEXT NOT NULL,
  num_steps INTEGER NOT NULL,
  data BLOB NOT NULL,  -- the whole pianola::Song, encoded by encode_song()
  PRIMARY KEY (queue_id, song_id)
) WITHOUT ROWID;
CREATE TABLE clips (
  queue_id TEXT NOT NULL,
  song_id TEXT NOT NULL,
  clip_index INTEGER NOT NULL,
  start_step INTEGER NOT NULL,
  num_steps INTEGER NOT NULL,
  PRIMARY KEY (queue_id, song_id, clip_index),
  FOREIGN KEY (queue_id, song_id) REFERENCES songs(queue_id, song_id)
) WITHOUT ROWID;
CREATE TABLE jobs (
  seq INTEGER PRIMARY KEY,
  job_id TEXT NOT NULL UNIQUE,
  queue_id TEXT NOT NULL REFERENCES queues(queue_id),
  kind INTEGER NOT NULL,
  priority INTEGER NOT NULL,
  song_id TEXT NOT NULL,
  clip_index INTEGER NOT NULL,
  clip_start_step INTEGER NOT NULL,
  clip_num_steps INTEGER NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('queued', 'leased', 'succeeded', 'failed', 'cancelled')),
  depends_on TEXT REFERENCES jobs(job_id),
  attempts INTEGER NOT NULL DEFAULT 0,
  expirations INTEGER NOT NULL DEFAULT 0,
  last_error TEXT NOT NULL DEFAULT '',
  checkpoint_version INTEGER NOT NULL DEFAULT 0,
  best_f1 REAL NOT NULL DEFAULT 0,
  env_steps INTEGER NOT NULL DEFAULT 0,
  lease_id TEXT UNIQUE,
  worker_id TEXT NOT NULL DEFAULT '',
  lease_expires_unix_s REAL NOT NULL DEFAULT 0,
  leases INTEGER NOT NULL DEFAULT 0,
  target_f1 REAL NOT NULL,
  step_budget INTEGER NOT NULL,
  FOREIGN KEY (queue_id, song_id, clip_index) REFERENCES clips(queue_id, song_id, clip_index),
  CHECK ((state = 'leased') = (lease_id IS NOT NULL))
);
CREATE INDEX jobs_runnable ON jobs(queue_id, state, priority DESC, seq);
CREATE INDEX jobs_by_expiry ON jobs(lease_expires_unix_s) WHERE state = 'leased';
CREATE INDEX jobs_by_dependency ON jobs(depends_on) WHERE depends_on IS NOT NULL;
CREATE TABLE job_errors (
  seq INTEGER PRIMARY KEY,
  job_id TEXT NOT NULL REFERENCES jobs(job_id),
  reason TEXT NOT NULL
);
CREATE INDEX job_errors_by_job ON job_errors(job_id, seq);
)sql"},
    // 2: queues stored in parts (Store::submit_part) stay invisible while staged = 1.
    {2, R"sql(
ALTER TABLE queues ADD COLUMN staged INTEGER NOT NULL DEFAULT 0;
)sql"},
};
static_assert(std::size(kMigrations) == kSchemaVersion, "one migration per schema version");

// The jobs every call but submit_part sees: those of queues not being stored in parts.
constexpr const char* kVisibleJob = "queue_id IN (SELECT queue_id FROM queues WHERE staged = 0)";

constexpr const char* kJobColumns =
    "job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, state, "
    "COALESCE(depends_on, ''), attempts, expirations, last_error, checkpoint_version, best_f1, env_steps, "
    "COALESCE(lease_id, ''), worker_id, lease_expires_unix_s, leases, target_f1, step_budget";

// ---- song blob ---------------------------------------------------------------------------------
// Layout (host byte order, which every supported host shares: little-endian): magic "PSNG1", then
// strings as u32 length + bytes, counts as u32, doubles as 8 bytes.

constexpr char kSongMagic[] = "PSNG1";

void put_raw(std::string& out, const void* p, size_t n) { out.append(static_cast<const char*>(p), n); }
template <class T>
void put(std::string& out, T v) {
  put_raw(out, &v, sizeof v);
}
void put_str(std::string& out, const std::string& s) {
  put(out, static_cast<uint32_t>(s.size()));
  out += s;
}

std::string encode_song(const Song& s) {
  std::string out(kSongMagic, sizeof kSongMagic - 1);
  put_str(out, s.song_id);
  put_str(out, s.title);
  put_str(out, s.source);
  put(out, static_cast<uint32_t>(s.notes.size()));
  for (const Note& n : s.notes) {
    put(out, n.pitch);
    put(out, n.velocity);
    put(out, n.onset_s);
    put(out, n.offset_s);
  }
  put(out, static_cast<uint32_t>(s.sustain.size()));
  for (const SustainEvent& e : s.sustain) {
    put(out, e.time_s);
    put(out, e.value);
  }
  put(out, s.stretch);
  return out;
}

class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  template <class T>
  bool get(T& v) {
    if (data_.size() - pos_ < sizeof v) return false;
    std::memcpy(&v, data_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return true;
  }
  bool get_str(std::string& s) {
    uint32_t n = 0;
    if (!get(n) || data_.size() - pos_ < n) return false;
    s.assign(data_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool get_magic() {
    constexpr size_t n = sizeof kSongMagic - 1;
    if (data_.substr(0, n) != std::string_view(kSongMagic, n)) return false;
    pos_ = n;
    return true;
  }
  bool done() const { return pos_ == data_.size(); }

 private:
  std::string_view data_;
  size_t pos_ = 0;
};

std::optional<Song> decode_song(std::string_view data) {
  Reader r(data);
  Song s;
  uint32_t count = 0;
  if (!r.get_magic() || !r.get_str(s.song_id) || !r.get_str(s.title) || !r.get_str(s.source) || !r.get(count))
    return std::nullopt;
  if (count > data.size()) return std::nullopt;  // each note takes bytes: a bound before resize
  s.notes.resize(count);
  for (Note& n : s.notes)
    if (!r.get(n.pitch) || !r.get(n.velocity) || !r.get(n.onset_s) || !r.get(n.offset_s)) return std::nullopt;
  if (!r.get(count) || count > data.size()) return std::nullopt;
  s.sustain.resize(count);
  for (SustainEvent& e : s.sustain)
    if (!r.get(e.time_s) || !r.get(e.value)) return std::nullopt;
  if (!r.get(s.stretch) || !r.done()) return std::nullopt;
  return s;
}

// ---- SQLite RAII -------------------------------------------------------------------------------

struct DbDeleter {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
struct StmtDeleter {
  void operator()(sqlite3_stmt* s) const { sqlite3_finalize(s); }
};
using DbPtr = std::unique_ptr<sqlite3, DbDeleter>;
using StmtPtr = std::unique_ptr<sqlite3_stmt, StmtDeleter>;

ErrorCode code_of(int rc) {
  switch (rc & 0xff) {
    case SQLITE_NOTADB:
    case SQLITE_CORRUPT:
      return ErrorCode::kCorrupt;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return ErrorCode::kUnavailable;
    case SQLITE_CANTOPEN:
      return ErrorCode::kNotFound;
    default:
      return ErrorCode::kInternal;
  }
}

uint32_t kind_mask(const std::vector<JobKind>& kinds) {
  if (kinds.empty()) return ~0u;
  uint32_t mask = 0;
  for (JobKind k : kinds)
    if (static_cast<uint32_t>(k) < 32) mask |= 1u << static_cast<uint32_t>(k);
  return mask;
}

// ---- the connection, its cached statements, and small helpers ------------------------------------

struct Conn {
  std::string path;
  DbPtr db;
  std::unordered_map<std::string, StmtPtr> statements;  // keyed by SQL text, prepared on first use

  Status error(int rc, std::string_view op) const {
    std::string msg = "scheduler store " + path + ": " + std::string(op) + ": " +
                      (db ? sqlite3_errmsg(db.get()) : sqlite3_errstr(rc));
    if ((rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT)
      msg += " (is " + path + " a pianola scheduler database? restore it or pass another --db)";
    if ((rc & 0xff) == SQLITE_BUSY) msg += " (another process holds the database locked)";
    return {code_of(rc), std::move(msg)};
  }

  Status exec(const char* sql, std::string_view op) {
    char* err = nullptr;
    int rc = sqlite3_exec(db.get(), sql, nullptr, nullptr, &err);
    if (rc == SQLITE_OK) return {};
    std::string what = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    if ((rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT)
      what += " (is " + path + " a pianola scheduler database? restore it or pass another --db)";
    return {code_of(rc), "scheduler store " + path + ": " + std::string(op) + ": " + what};
  }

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

  Result<sqlite3_stmt*> prepare(const std::string& sql, std::string_view op) {
    auto it = statements.find(sql);
    if (it != statements.end()) return it->second.get();
    sqlite3_stmt* raw = nullptr;
    int rc = sqlite3_prepare_v3(db.get(), sql.c_str(), static_cast<int>(sql.size() + 1), SQLITE_PREPARE_PERSISTENT,
                                &raw, nullptr);
    StmtPtr s(raw);
    if (rc != SQLITE_OK) return error(rc, std::string(op) + " (prepare)");
    sqlite3_stmt* p = s.get();
    statements.emplace(sql, std::move(s));
    return p;
  }

  // True while Store::batch runs: every Transaction is then a savepoint inside the batch's
  // transaction, and nothing is committed until the batch commits.
  bool in_batch = false;

  // kInternal when a batch's transaction is gone: SQLite rolls a whole transaction back on some
  // errors (a full disk, I/O errors, out of memory). Without this check the calls after such an
  // error would commit one by one in autocommit mode, and the batch, which reports the loss, would
  // be replayed on top of them.
  Status check_batch(std::string_view op) const {
    if (!in_batch || sqlite3_get_autocommit(db.get()) == 0) return {};
    return {ErrorCode::kInternal, "scheduler store " + path + ": " + std::string(op) +
                                      ": the batch's transaction was rolled back by an earlier error; nothing of "
                                      "the batch is committed"};
  }

  // BEGIN IMMEDIATE (or a deferred BEGIN for reads) ... COMMIT; rolls back unless commit()
  // succeeded. Inside a batch it is SAVEPOINT ... RELEASE instead: a call that fails undoes its own
  // changes only, and its successful changes commit with the batch.
  class Transaction {
   public:
    enum class Mode { kWrite, kRead };
    explicit Transaction(Conn& impl, Mode mode = Mode::kWrite) : impl_(impl), mode_(mode) {}
    ~Transaction() {
      if (!open_) return;
      if (savepoint_)
        sqlite3_exec(impl_.db.get(), "ROLLBACK TO call; RELEASE call", nullptr, nullptr, nullptr);
      else
        sqlite3_exec(impl_.db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
    }
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    Status begin(std::string_view op) {
      PIANOLA_RETURN_IF_ERROR(impl_.check_batch(op));
      savepoint_ = impl_.in_batch;
      const char* sql = savepoint_ ? "SAVEPOINT call" : mode_ == Mode::kWrite ? "BEGIN IMMEDIATE" : "BEGIN";
      PIANOLA_RETURN_IF_ERROR(impl_.exec(sql, std::string(op) + " (begin)"));
      open_ = true;
      return {};
    }
    Status commit(std::string_view op) {
      PIANOLA_RETURN_IF_ERROR(impl_.exec(savepoint_ ? "RELEASE call" : "COMMIT", std::string(op) + " (commit)"));
      open_ = false;
      return {};
    }

   private:
    Conn& impl_;
    const Mode mode_;
    bool open_ = false;
    bool savepoint_ = false;
  };

  static JobRecord read_job(const Query& q, int c0 = 0) {
    JobRecord j;
    int c = c0;
    j.job_id = q.text(c++);
    j.queue_id = q.text(c++);
    j.kind = static_cast<JobKind>(q.u32(c++));
    j.priority = q.i32(c++);
    j.song_id = q.text(c++);
    j.clip_index = q.u32(c++);
    j.clip_start_step = q.u32(c++);
    j.clip_num_steps = q.u32(c++);
    j.state = q.text(c++);
    j.depends_on = q.text(c++);
    j.attempts = q.u32(c++);
    j.expirations = q.u32(c++);
    j.last_error = q.text(c++);
    j.checkpoint_version = q.u64(c++);
    j.best_f1 = q.f32(c++);
    j.env_steps = q.u64(c++);
    j.lease_id = q.text(c++);
    j.worker_id = q.text(c++);
    j.lease_expires_unix_s = q.f64(c++);
    j.leases = q.u64(c++);
    j.target_f1 = q.f32(c++);
    j.step_budget = q.u64(c++);
    return j;
  }

  Status load_errors(JobRecord& j) {
    static const std::string kSql = "SELECT reason FROM job_errors WHERE job_id = ?1 ORDER BY seq";
    auto s = prepare(kSql, "reading job errors");
    if (!s.ok()) return s.status();
    Query q(*this, *s, "reading job errors");
    q.bind(1, j.job_id);
    j.errors.clear();
    for (;;) {
      auto row = q.step();
      if (!row.ok()) return row.status();
      if (!*row) return {};
      j.errors.push_back(q.text(0));
    }
  }

  // The jobs selected by `where` (a clause over jobs with ?1 bound to `arg` when non-empty).
  Result<std::vector<JobRecord>> select_jobs(const std::string& where, const std::string* arg, std::string_view op) {
    const std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs " + where + " ORDER BY seq";
    auto s = prepare(sql, op);
    if (!s.ok()) return s.status();
    std::vector<JobRecord> out;
    {
      Query q(*this, *s, op);
      if (arg != nullptr) q.bind(1, *arg);
      for (;;) {
        auto row = q.step();
        if (!row.ok()) return row.status();
        if (!*row) break;
        out.push_back(read_job(q));
      }
    }
    for (JobRecord& j : out) PIANOLA_RETURN_IF_ERROR(load_errors(j));
    return out;
  }

  Status add_error(const std::string& job_id, const std::string& reason, std::string_view op) {
    static const std::string kSql = "INSERT INTO job_errors (job_id, reason) VALUES (?1, ?2)";
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, job_id).bind(2, reason);
    return q.run();
  }

  // Runs a statement that changes rows keyed by one text argument; returns sqlite3_changes().
  Result<int> change(const std::string& sql, const std::string& arg, std::string_view op) {
    auto s = prepare(sql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, arg);
    PIANOLA_RETURN_IF_ERROR(q.run());
    return q.changes();
  }

  // The state of one job, nullopt if there is no such job.
  Result<std::optional<std::string>> job_state(const std::string& job_id, std::string_view op) {
    static const std::string kSql = std::string("SELECT state FROM jobs WHERE job_id = ?1 AND ") + kVisibleJob;
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, job_id);
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return std::optional<std::string>();
    return std::optional<std::string>(q.text(0));
  }

  Result<bool> queue_exists(const std::string& queue_id, std::string_view op) {
    static const std::string kSql = "SELECT 1 FROM queues WHERE queue_id = ?1 AND staged = 0";
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, queue_id);
    return q.step();
  }
};

using Query = Conn::Query;
using Transaction = Conn::Transaction;

}  // namespace

struct Store::Impl : Conn {};

Store::Store(std::string path, StoreOptions options)
    : path_(std::move(path)), options_(options), impl_(std::make_unique<Impl>()) {
  impl_->path = path_;
}
Store::~Store() = default;

// ---- open and migrate --------------------------------------------------------------------------

Result<std::unique_ptr<Store>> Store::open(const std::string& path, const StoreOptions& options) {
  if (path.empty()) return invalid_argument("scheduler store: empty database path (pass --db PATH)");
  if (options.max_attempts == 0) return invalid_argument("scheduler store " + path + ": max_attempts must be >= 1");
  std::unique_ptr<Store> store(new Store(path, options));
  Impl& impl = *store->impl_;
  sqlite3* raw = nullptr;
  int rc =
      sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  impl.db.reset(raw);
  if (rc != SQLITE_OK) return impl.error(rc, "opening the database");
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, options.busy_timeout_ms);

  // journal_mode is the first statement that reads the file: a non-database fails here.
  {
    auto s = impl.prepare("PRAGMA journal_mode = WAL", "setting WAL journal mode");
    if (!s.ok()) return s.status();
    Query q(impl, *s, "setting WAL journal mode");
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row || q.text(0) != "wal")
      return internal_error("scheduler store " + path + ": the database refused WAL journal mode (got '" +
                            (*row ? q.text(0) : std::string()) + "'); is it on a network file system?");
  }
  impl.statements.clear();  // pragmas need not stay prepared
  PIANOLA_RETURN_IF_ERROR(
      impl.exec(options.synchronous == Synchronous::kFull ? "PRAGMA synchronous = FULL" : "PRAGMA synchronous = NORMAL",
                "setting synchronous"));
  PIANOLA_RETURN_IF_ERROR(impl.exec("PRAGMA foreign_keys = ON", "enabling foreign keys"));

  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("migrating the schema"));
  PIANOLA_RETURN_IF_ERROR(
      impl.exec("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL PRIMARY KEY, applied_unix_s REAL)",
                "creating schema_version"));
  int version = 0;
  {
    auto s = impl.prepare("SELECT COALESCE(MAX(version), 0) FROM schema_version", "reading schema_version");
    if (!s.ok()) return s.status();
    Query q(impl, *s, "reading schema_version");
    auto row = q.step();
    if (!row.ok()) return row.status();
    version = static_cast<int>(q.i64(0));
  }
  if (version > kSchemaVersion)
    return invalid_argument("scheduler store " + path + ": database schema version " + std::to_string(version) +
                            " is newer than this pianola knows (" + std::to_string(kSchemaVersion) +
                            "); run a newer pianola on it, or pass another --db");
  for (const Migration& m : kMigrations) {
    if (m.version <= version) continue;
    const std::string op = "migrating the schema to version " + std::to_string(m.version);
    PIANOLA_RETURN_IF_ERROR(impl.exec(m.sql, op));
    auto s = impl.prepare(
        "INSERT INTO schema_version (version, applied_unix_s) VALUES (?1, (julianday('now') - 2440587.5) * 86400.0)",
        op);
    if (!s.ok()) return s.status();
    Query q(impl, *s, op);
    q.bind(1, static_cast<int64_t>(m.version));
    PIANOLA_RETURN_IF_ERROR(q.run());
    version = m.version;
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit("migrating the schema"));
  store->schema_version_ = version;
  return store;
}

// ---- batches -----------------------------------------------------------------------------------

Status Store::batch(const std::function<Status()>& body) {
  Impl& impl = *impl_;
  if (impl.in_batch) return invalid_argument("scheduler store " + path_ + ": batch: batches do not nest");
  PIANOLA_RETURN_IF_ERROR(impl.exec("BEGIN IMMEDIATE", "batch (begin)"));
  impl.in_batch = true;
  Status st = body();
  if (st.ok()) st = impl.check_batch("batch");
  impl.in_batch = false;
  if (st.ok()) st = impl.exec("COMMIT", "batch (commit)");
  // A failed COMMIT may leave the transaction open (SQLITE_BUSY, some I/O errors): end it, so that
  // nothing of the batch is committed later by accident.
  if (!st.ok() && sqlite3_get_autocommit(impl.db.get()) == 0)
    sqlite3_exec(impl.db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
  return st;
}

// ---- submit ------------------------------------------------------------------------------------

PreparedSubmission Store::prepare(QueueSubmission s) {
  PreparedSubmission p;
  for (size_t i = 0; i < s.songs.size(); ++i) {
    const Song& song = s.songs[i];
    auto traj = music::make_trajectory(song);
    if (!traj.ok()) {
      p.rejected.push_back({song.source.empty() ? song.song_id : song.source, traj.status().message()});
      continue;
    }
    p.accepted.push_back({i, static_cast<uint32_t>(traj->num_steps()), music::split_clips(*traj, song.song_id)});
  }
  p.submission = std::move(s);
  return p;
}

Result<SubmitResult> Store::submit(const QueueSubmission& s, double now_unix_s) {
  return submit(prepare(s), now_unix_s);
}

Result<SubmitResult> Store::submit(const PreparedSubmission& p, double now_unix_s) {
  StagedSubmission progress;
  auto r = submit_part(p, progress, std::numeric_limits<uint32_t>::max(), now_unix_s);
  if (!r.ok()) return r.status();
  PIANOLA_CHECK(r->has_value(), "a submission in one part was left unfinished");
  return std::move(**r);
}

Result<std::optional<SubmitResult>> Store::submit_part(const PreparedSubmission& p, StagedSubmission& progress,
                                                       uint32_t max_jobs, double now_unix_s) {
  const QueueSubmission& s = p.submission;
  const std::string where = "scheduler store " + path_ + ": submit '" + s.request_id + "'";
  const bool first = progress.queue_id.empty();
  if (max_jobs == 0) return invalid_argument(where + ": max_jobs must be > 0");
  if (first) {
    if (s.request_id.empty()) return invalid_argument("scheduler store " + path_ + ": submit: empty request_id");
    if (s.songs.empty()) return invalid_argument(where + ": no songs");
    std::set<std::string> ids;
    for (const Song& song : s.songs) {
      if (song.song_id.empty())
        return invalid_argument(where + ": a song (source '" + song.source + "') has no song_id");
      if (!ids.insert(song.song_id).second) return invalid_argument(where + ": song_id '" + song.song_id + "' repeats");
    }
    if (!std::isfinite(s.target_f1)) return invalid_argument(where + ": target_f1 is not finite");
    for (size_t i = 0; i < p.accepted.size(); ++i)  // prepare() made it from this very submission
      PIANOLA_CHECK(p.accepted[i].song < s.songs.size() && (i == 0 || p.accepted[i - 1].song < p.accepted[i].song),
                    "a PreparedSubmission that prepare() did not make");
  }
  const auto& accepted = p.accepted;
  const auto& rejected = p.rejected;
  uint32_t total_jobs = 0;
  for (const auto& a : accepted) total_jobs += static_cast<uint32_t>(a.clips.size());

  Impl& impl = *impl_;
  const std::string_view op = "submit";
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin(op));
  SubmitResult out;
  out.queue_id = progress.queue_id;
  out.songs_accepted = static_cast<uint32_t>(accepted.size());
  out.jobs_created = total_jobs;
  out.rejected = rejected;
  if (first) {
    bool found = false, staged = false;
    {
      static const std::string kSql =
          "SELECT queue_id, songs_accepted, jobs_created, staged FROM queues WHERE request_id = ?1";
      auto st = impl.prepare(kSql, "submit (looking up request_id)");
      if (!st.ok()) return st.status();
      Query q(impl, *st, "submit (looking up request_id)");
      q.bind(1, s.request_id);
      auto row = q.step();
      if (!row.ok()) return row.status();
      if (*row) {
        found = true;
        out.queue_id = q.text(0);
        out.songs_accepted = q.u32(1);
        out.jobs_created = q.u32(2);
        out.duplicate = true;
        staged = q.i64(3) != 0;
      }
    }
    if (staged)
      return unavailable(where + ": an earlier copy of this request is still being stored (queue " + out.queue_id +
                         "); its reply answers this one");
    if (found) {
      out.rejected.clear();
      static const std::string kSql = "SELECT source, reason FROM rejections WHERE queue_id = ?1 ORDER BY rowid";
      auto st = impl.prepare(kSql, "submit (reading rejections)");
      if (!st.ok()) return st.status();
      Query q(impl, *st, "submit (reading rejections)");
      q.bind(1, out.queue_id);
      for (;;) {
        auto row = q.step();
        if (!row.ok()) return row.status();
        if (!*row) break;
        out.rejected.push_back({q.text(0), q.text(1)});
      }
      return std::optional<SubmitResult>(std::move(out));  // the transaction rolls back: nothing was written
    }
    if (accepted.empty()) {
      std::string reasons;
      for (const SongRejection& r : rejected) reasons += "; " + r.source + ": " + r.reason;
      return invalid_argument(where + ": every song was rejected" + reasons);
    }
    int64_t seq = 0;
    {
      static const std::string kSql = "SELECT COALESCE(MAX(seq), 0) + 1 FROM queues";
      auto st = impl.prepare(kSql, "submit (numbering the queue)");
      if (!st.ok()) return st.status();
      Query q(impl, *st, "submit (numbering the queue)");
      auto row = q.step();
      if (!row.ok()) return row.status();
      seq = q.i64(0);
    }
    char id[32];
    std::snprintf(id, sizeof id, "q%06lld", static_cast<long long>(seq));
    out.queue_id = id;
    {
      // Staged until its last job is stored: no other call sees the queue or its jobs before.
      static const std::string kSql =
          "INSERT INTO queues (seq, queue_id, request_id, client, kind, priority, target_f1, step_budget, "
          "songs_accepted, jobs_created, created_unix_s, staged) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, 1)";
      auto st = impl.prepare(kSql, "submit (inserting the queue)");
      if (!st.ok()) return st.status();
      Query q(impl, *st, "submit (inserting the queue)");
      q.bind(1, seq)
          .bind(2, out.queue_id)
          .bind(3, s.request_id)
          .bind(4, s.client)
          .bind(5, static_cast<uint32_t>(s.kind))
          .bind(6, s.priority)
          .bind(7, s.target_f1)
          .bind(8, s.step_budget)
          .bind(9, out.songs_accepted)
          .bind(10, out.jobs_created)
          .bind(11, now_unix_s);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    for (const SongRejection& r : rejected) {
      static const std::string kSql = "INSERT INTO rejections (queue_id, source, reason) VALUES (?1, ?2, ?3)";
      auto st = impl.prepare(kSql, "submit (inserting a rejection)");
      if (!st.ok()) return st.status();
      Query q(impl, *st, "submit (inserting a rejection)");
      q.bind(1, out.queue_id).bind(2, r.source).bind(3, r.reason);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
  }

  // Jobs [from, to) of the submission, numbered across its songs in order; a song is stored with
  // its first clip.
  static const std::string kSongSql =
      "INSERT INTO songs (queue_id, song_id, title, source, num_steps, data) VALUES (?1, ?2, ?3, ?4, ?5, ?6)";
  static const std::string kClipSql =
      "INSERT INTO clips (queue_id, song_id, clip_index, start_step, num_steps) VALUES (?1, ?2, ?3, ?4, ?5)";
  static const std::string kJobSql =
      "INSERT INTO jobs (job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, "
      "state, target_f1, step_budget) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'queued', ?9, ?10)";
  auto song_st = impl.prepare(kSongSql, "submit (inserting a song)");
  if (!song_st.ok()) return song_st.status();
  auto clip_st = impl.prepare(kClipSql, "submit (inserting a clip)");
  if (!clip_st.ok()) return clip_st.status();
  auto job_st = impl.prepare(kJobSql, "submit (inserting a job)");
  if (!job_st.ok()) return job_st.status();
  const uint32_t from = progress.jobs_stored;
  const uint32_t to = total_jobs - from > max_jobs ? from + max_jobs : total_jobs;
  uint32_t n = 0;  // number of the first job of the song at hand
  for (const auto& a : accepted) {
    const uint32_t count = static_cast<uint32_t>(a.clips.size());
    if (n + count <= from || n >= to) {
      n += count;
      continue;
    }
    const Song& song = s.songs[a.song];
    if (n >= from) {
      Query q(impl, *song_st, "submit (inserting a song)");
      q.bind(1, out.queue_id)
          .bind(2, song.song_id)
          .bind(3, song.title)
          .bind(4, song.source)
          .bind(5, a.num_steps)
          .bind_blob(6, encode_song(song));
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    for (uint32_t k = std::max(from, n) - n; k < count && n + k < to; ++k) {
      const Clip& c = a.clips[k];
      {
        Query q(impl, *clip_st, "submit (inserting a clip)");
        q.bind(1, out.queue_id).bind(2, c.song_id).bind(3, c.index).bind(4, c.start_step).bind(5, c.num_steps);
        PIANOLA_RETURN_IF_ERROR(q.run());
      }
      Query q(impl, *job_st, "submit (inserting a job)");
      q.bind(1, out.queue_id + "-" + std::to_string(n + k))
          .bind(2, out.queue_id)
          .bind(3, static_cast<uint32_t>(s.kind))
          .bind(4, s.priority)
          .bind(5, c.song_id)
          .bind(6, c.index)
          .bind(7, c.start_step)
          .bind(8, c.num_steps)
          .bind(9, s.target_f1)
          .bind(10, s.step_budget);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    n += count;
  }
  if (to == total_jobs) {
    static const std::string kSql = "UPDATE queues SET staged = 0 WHERE queue_id = ?1";
    auto r = impl.change(kSql, out.queue_id, "submit (publishing the queue)");
    if (!r.ok()) return r.status();
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit(op));
  progress.queue_id = out.queue_id;
  progress.jobs_stored = to;
  if (to < total_jobs) return std::optional<SubmitResult>();
  return std::optional<SubmitResult>(std::move(out));
}

Result<int> Store::discard_staged() {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("discard_staged"));
  int queues = 0;
  // Children first (foreign keys); a staged queue has no leases, errors or dependants yet.
  for (const char* table : {"jobs", "clips", "songs", "rejections", "queues"}) {
    const std::string sql =
        std::string("DELETE FROM ") + table + " WHERE queue_id IN (SELECT queue_id FROM queues WHERE staged = 1)";
    auto st = impl.prepare(sql, "discard_staged");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "discard_staged");
    PIANOLA_RETURN_IF_ERROR(q.run());
    queues = q.changes();  // the last statement deletes the queues themselves
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit("discard_staged"));
  return queues;
}

Result<JobRecord> Store::add_job(const NewJob& j) {
  Impl& impl = *impl_;
  const std::string where = "scheduler store " + path_ + ": add_job to queue '" + j.queue_id + "'";
  if (!std::isfinite(j.target_f1)) return invalid_argument(where + ": target_f1 is not finite");
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("add_job"));
  auto exists = impl.queue_exists(j.queue_id, "add_job (queue)");
  if (!exists.ok()) return exists.status();
  if (!*exists) return not_found(where + ": no such queue");
  uint32_t start = 0, steps = 0;
  {
    static const std::string kSql =
        "SELECT start_step, num_steps FROM clips WHERE queue_id = ?1 AND song_id = ?2 AND clip_index = ?3";
    auto st = impl.prepare(kSql, "add_job (clip)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "add_job (clip)");
    q.bind(1, j.queue_id).bind(2, j.song_id).bind(3, j.clip_index);
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return not_found(where + ": no clip " + std::to_string(j.clip_index) + " of song '" + j.song_id + "'");
    start = q.u32(0);
    steps = q.u32(1);
  }
  if (!j.depends_on.empty()) {
    auto dep = impl.job_state(j.depends_on, "add_job (dependency)");
    if (!dep.ok()) return dep.status();
    if (!dep->has_value()) return not_found(where + ": dependency '" + j.depends_on + "' is not a job");
  }
  uint32_t n = 0;
  {
    static const std::string kSql = "SELECT COUNT(*) FROM jobs WHERE queue_id = ?1";
    auto st = impl.prepare(kSql, "add_job (numbering)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "add_job (numbering)");
    q.bind(1, j.queue_id);
    auto row = q.step();
    if (!row.ok()) return row.status();
    n = q.u32(0);
  }
  const std::string job_id = j.queue_id + "-" + std::to_string(n);
  {
    static const std::string kSql =
        "INSERT INTO jobs (job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, "
        "state, depends_on, target_f1, step_budget) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'queued', ?9, ?10, ?11)";
    auto st = impl.prepare(kSql, "add_job (insert)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "add_job (insert)");
    q.bind(1, job_id)
        .bind(2, j.queue_id)
        .bind(3, static_cast<uint32_t>(j.kind))
        .bind(4, j.priority)
        .bind(5, j.song_id)
        .bind(6, j.clip_index)
        .bind(7, start)
        .bind(8, steps)
        .bind(10, j.target_f1)
        .bind(11, j.step_budget);
    if (j.depends_on.empty())
      q.bind_null(9);
    else
      q.bind(9, j.depends_on);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit("add_job"));
  return job(job_id);
}

// ---- leases ------------------------------------------------------------------------------------

Result<std::optional<JobRecord>> Store::grant(const std::string& worker_id, const std::vector<JobKind>& kinds,
                                              double now_unix_s, double lease_s) {
  if (worker_id.empty()) return invalid_argument("scheduler store " + path_ + ": grant: empty worker_id");
  if (!std::isfinite(now_unix_s) || !std::isfinite(lease_s) || lease_s <= 0)
    return invalid_argument("scheduler store " + path_ + ": grant: now and lease_s must be finite, lease_s > 0");
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("grant"));
  // Each queue's best runnable job (an index seek per queue), then the best of those heads.
  static const std::string kPick = R"sql(
WITH heads AS (
  SELECT q.last_granted AS last_granted,
         (SELECT j.seq FROM jobs j
           WHERE j.queue_id = q.queue_id AND j.state = 'queued' AND ((1 << j.kind) & ?1) != 0
             AND (j.depends_on IS NULL
                  OR EXISTS (SELECT 1 FROM jobs d WHERE d.job_id = j.depends_on AND d.state = 'succeeded'))
           ORDER BY j.priority DESC, j.seq LIMIT 1) AS head
  FROM queues q WHERE q.staged = 0)
SELECT j.seq, j.queue_id FROM heads h JOIN jobs j ON j.seq = h.head
ORDER BY j.priority DESC, h.last_granted, j.seq LIMIT 1)sql";
  int64_t seq = 0;
  std::string queue_id;
  {
    auto st = impl.prepare(kPick, "grant (picking a job)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "grant (picking a job)");
    q.bind(1, static_cast<int64_t>(kind_mask(kinds)));
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return std::optional<JobRecord>();
    seq = q.i64(0);
    queue_id = q.text(1);
  }
  {
    static const std::string kSql =
        "UPDATE jobs SET state = 'leased', lease_id = job_id || '#' || (leases + 1), worker_id = ?2, "
        "lease_expires_unix_s = ?3, leases = leases + 1 WHERE seq = ?1";
    auto st = impl.prepare(kSql, "grant (leasing the job)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "grant (leasing the job)");
    q.bind(1, seq).bind(2, worker_id).bind(3, now_unix_s + lease_s);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  {
    static const std::string kSql =
        "UPDATE queues SET last_granted = (SELECT MAX(last_granted) FROM queues) + 1 WHERE queue_id = ?1";
    auto r = impl.change(kSql, queue_id, "grant (queue fairness)");
    if (!r.ok()) return r.status();
  }
  JobRecord out;
  {
    static const std::string kSql = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE seq = ?1";
    auto st = impl.prepare(kSql, "grant (reading the job)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "grant (reading the job)");
    q.bind(1, seq);
    auto row = q.step();
    if (!row.ok()) return row.status();
    PIANOLA_CHECK(*row, "the job just leased is gone");
    out = Impl::read_job(q);
  }
  PIANOLA_RETURN_IF_ERROR(impl.load_errors(out));
  PIANOLA_RETURN_IF_ERROR(tx.commit("grant"));
  return std::optional<JobRecord>(std::move(out));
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
  int64_t seq = 0;
  std::string job_id;
  uint32_t attempts = 0;
  {
    static const std::string kSql = "SELECT seq, job_id, attempts FROM jobs WHERE lease_id = ?1 AND state = 'leased'";
    auto st = impl.prepare(kSql, "finish (finding the lease)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "finish (finding the lease)");
    q.bind(1, lease_id);
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return not_found("scheduler store " + path_ + ": finish: lease '" + lease_id + "' is not held");
    seq = q.i64(0);
    job_id = q.text(1);
    attempts = q.u32(2);
  }
  const char* state = kSucceeded;
  std::string error;
  if (outcome == JobOutcome::kFailed) {
    ++attempts;
    error = "attempt " + std::to_string(attempts) + " (lease " + lease_id + "): " + reason;
    state = attempts >= options_.max_attempts ? kFailed : kQueued;
  } else if (outcome == JobOutcome::kCancelled) {
    state = kCancelled;
    if (!reason.empty()) error = "cancelled by the worker (lease " + lease_id + "): " + reason;
  } else if (outcome == JobOutcome::kReleased) {
    state = kQueued;  // given back unfinished: no attempt counted, the checkpoint is kept
  } else if (outcome != JobOutcome::kSucceeded) {
    return invalid_argument("scheduler store " + path_ + ": finish: unknown outcome " +
                            std::to_string(static_cast<uint32_t>(outcome)));
  }
  {
    static const std::string kSql =
        "UPDATE jobs SET state = ?2, attempts = ?3, last_error = CASE WHEN ?4 = '' THEN last_error ELSE ?4 END, "
        "lease_id = NULL, worker_id = '', lease_expires_unix_s = 0 WHERE seq = ?1";
    auto st = impl.prepare(kSql, "finish (updating the job)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "finish (updating the job)");
    q.bind(1, seq).bind(2, state).bind(3, attempts).bind(4, error);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  if (!error.empty()) PIANOLA_RETURN_IF_ERROR(impl.add_error(job_id, error, "finish (recording the reason)"));
  return tx.commit("finish");
}

Result<int> Store::expire(double now_unix_s) {
  Impl& impl = *impl_;
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin("expire"));
  struct Expired {
    int64_t seq;
    std::string job_id, lease_id, worker_id;
    double expires;
  };
  std::vector<Expired> expired;
  {
    static const std::string kSql =
        "SELECT seq, job_id, lease_id, worker_id, lease_expires_unix_s FROM jobs "
        "WHERE state = 'leased' AND lease_expires_unix_s <= ?1 ORDER BY seq";
    auto st = impl.prepare(kSql, "expire (finding leases)");
    if (!st.ok()) return st.status();
    Query q(impl, *st, "expire (finding leases)");
    q.bind(1, now_unix_s);
    for (;;) {
      auto row = q.step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      expired.push_back({q.i64(0), q.text(1), q.text(2), q.text(3), q.f64(4)});
    }
  }
  static const std::string kSql =
      "UPDATE jobs SET state = 'queued', expirations = expirations + 1, last_error = ?2, lease_id = NULL, "
      "worker_id = '', lease_expires_unix_s = 0 WHERE seq = ?1";
  auto st = impl.prepare(kSql, "expire (requeueing)");
  if (!st.ok()) return st.status();
  for (const Expired& e : expired) {
    char when[64];
    std::snprintf(when, sizeof when, "%.3f", e.expires);
    const std::string reason = "lease " + e.lease_id + " of worker " + e.worker_id + " expired at " + when;
    {
      Query q(impl, *st, "expire (requeueing)");
      q.bind(1, e.seq).bind(2, reason);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    PIANOLA_RETURN_IF_ERROR(impl.add_error(e.job_id, reason, "expire (recording the reason)"));
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit("expire"));
  return static_cast<int>(expired.size());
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

// ---- reads -------------------------------------------------------------------------------------

Result<std::vector<JobRecord>> Store::jobs(const std::string& queue_id) {
  // One read transaction so the job rows and their errors are one snapshot.
  Transaction tx(*impl_, Transaction::Mode::kRead);
  PIANOLA_RETURN_IF_ERROR(tx.begin("jobs"));
  auto out = queue_id.empty()
                 ? impl_->select_jobs(std::string("WHERE ") + kVisibleJob, nullptr, "jobs")
                 : impl_->select_jobs(std::string("WHERE queue_id = ?1 AND ") + kVisibleJob, &queue_id, "jobs");
  if (!out.ok()) return out.status();
  PIANOLA_RETURN_IF_ERROR(tx.commit("jobs"));
  return out;
}

Result<JobRecord> Store::job(const std::string& job_id) {
  auto out = impl_->select_jobs(std::string("WHERE job_id = ?1 AND ") + kVisibleJob, &job_id, "job");
  if (!out.ok()) return out.status();
  if (out->empty()) return not_found("scheduler store " + path_ + ": no job '" + job_id + "'");
  return std::move(out->front());
}

Result<Song> Store::song(const std::string& queue_id, const std::string& song_id) {
  static const std::string kSql = "SELECT data FROM songs WHERE queue_id = ?1 AND song_id = ?2";
  auto st = impl_->prepare(kSql, "song");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "song");
  q.bind(1, queue_id).bind(2, song_id);
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return not_found("scheduler store " + path_ + ": no song '" + song_id + "' in queue '" + queue_id + "'");
  auto s = decode_song(q.blob(0));
  if (!s)
    return corrupt("scheduler store " + path_ + ": song '" + song_id + "' of queue '" + queue_id +
                   "' does not decode (damaged database?)");
  return std::move(*s);
}

Result<std::vector<QueueCounts>> Store::queue_counts() {
  static const std::string kSql = R"sql(
SELECT q.queue_id, q.request_id, q.client, q.priority,
       COUNT(CASE WHEN j.state = 'queued' THEN 1 END), COUNT(CASE WHEN j.state = 'leased' THEN 1 END),
       COUNT(CASE WHEN j.state = 'succeeded' THEN 1 END), COUNT(CASE WHEN j.state = 'failed' THEN 1 END),
       COUNT(CASE WHEN j.state = 'cancelled' THEN 1 END)
FROM queues q LEFT JOIN jobs j ON j.queue_id = q.queue_id WHERE q.staged = 0 GROUP BY q.seq ORDER BY q.seq)sql";
  auto st = impl_->prepare(kSql, "queue_counts");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "queue_counts");
  std::vector<QueueCounts> out;
  for (;;) {
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return out;
    out.push_back({q.text(0), q.text(1), q.text(2), q.i32(3), q.u32(4), q.u32(5), q.u32(6), q.u32(7), q.u32(8)});
  }
}

}  // namespace pianola::scheduler
