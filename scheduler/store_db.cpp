// The store's connection: SQLite errors as Status, cached statements, transactions and batches, and
// the small queries several calls share.
#include <cstdio>
#include <utility>

#include "common/checkpoint/archive.h"
#include "scheduler/store_internal.h"

namespace pianola::scheduler {
namespace store_internal {
namespace {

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

}  // namespace

// ---- the connection, its cached statements, and small helpers ------------------------------------

Status Conn::error(int rc, std::string_view op) const {
  std::string msg =
      "scheduler store " + path + ": " + std::string(op) + ": " + (db ? sqlite3_errmsg(db.get()) : sqlite3_errstr(rc));
  if ((rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT)
    msg += " (is " + path + " a pianola scheduler database? restore it or pass another --db)";
  if ((rc & 0xff) == SQLITE_BUSY) msg += " (another process holds the database locked)";
  return {code_of(rc), std::move(msg)};
}

Status Conn::exec(const char* sql, std::string_view op) {
  char* err = nullptr;
  int rc = sqlite3_exec(db.get(), sql, nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return {};
  std::string what = err ? err : sqlite3_errstr(rc);
  sqlite3_free(err);
  if ((rc & 0xff) == SQLITE_NOTADB || (rc & 0xff) == SQLITE_CORRUPT)
    what += " (is " + path + " a pianola scheduler database? restore it or pass another --db)";
  return {code_of(rc), "scheduler store " + path + ": " + std::string(op) + ": " + what};
}

Result<sqlite3_stmt*> Conn::prepare(const std::string& sql, std::string_view op) {
  auto it = statements.find(sql);
  if (it != statements.end()) return it->second.get();
  sqlite3_stmt* raw = nullptr;
  int rc = sqlite3_prepare_v3(db.get(), sql.c_str(), static_cast<int>(sql.size() + 1), SQLITE_PREPARE_PERSISTENT, &raw,
                              nullptr);
  StmtPtr s(raw);
  if (rc != SQLITE_OK) return error(rc, std::string(op) + " (prepare)");
  sqlite3_stmt* p = s.get();
  statements.emplace(sql, std::move(s));
  return p;
}

Status Conn::check_batch(std::string_view op) const {
  if (!in_batch || sqlite3_get_autocommit(db.get()) == 0) return {};
  return {ErrorCode::kInternal, "scheduler store " + path + ": " + std::string(op) +
                                    ": the batch's transaction was rolled back by an earlier error; nothing of "
                                    "the batch is committed"};
}

Conn::Transaction::~Transaction() {
  if (!open_) return;
  if (savepoint_)
    sqlite3_exec(impl_.db.get(), "ROLLBACK TO call; RELEASE call", nullptr, nullptr, nullptr);
  else
    sqlite3_exec(impl_.db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
}

Status Conn::Transaction::begin(std::string_view op) {
  PIANOLA_RETURN_IF_ERROR(impl_.check_batch(op));
  savepoint_ = impl_.in_batch;
  const char* sql = savepoint_ ? "SAVEPOINT call" : mode_ == Mode::kWrite ? "BEGIN IMMEDIATE" : "BEGIN";
  PIANOLA_RETURN_IF_ERROR(impl_.exec(sql, std::string(op) + " (begin)"));
  open_ = true;
  return {};
}

Status Conn::Transaction::commit(std::string_view op) {
  PIANOLA_RETURN_IF_ERROR(impl_.exec(savepoint_ ? "RELEASE call" : "COMMIT", std::string(op) + " (commit)"));
  open_ = false;
  return {};
}

JobRecord Conn::read_job(const Query& q, int c0) {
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

Status Conn::load_errors(JobRecord& j) {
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

Result<std::vector<JobRecord>> Conn::select_jobs(const std::string& where, const std::string* arg,
                                                 std::string_view op) {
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

Status Conn::add_error(const std::string& job_id, const std::string& reason, std::string_view op) {
  static const std::string kSql = "INSERT INTO job_errors (job_id, reason) VALUES (?1, ?2)";
  auto s = prepare(kSql, op);
  if (!s.ok()) return s.status();
  Query q(*this, *s, op);
  q.bind(1, job_id).bind(2, reason);
  return q.run();
}

Result<int> Conn::change(const std::string& sql, const std::string& arg, std::string_view op) {
  auto s = prepare(sql, op);
  if (!s.ok()) return s.status();
  Query q(*this, *s, op);
  q.bind(1, arg);
  PIANOLA_RETURN_IF_ERROR(q.run());
  return q.changes();
}

Result<std::optional<std::string>> Conn::job_state(const std::string& job_id, std::string_view op) {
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

Result<bool> Conn::queue_exists(const std::string& queue_id, std::string_view op) {
  static const std::string kSql = "SELECT 1 FROM queues WHERE queue_id = ?1 AND staged = 0";
  auto s = prepare(kSql, op);
  if (!s.ok()) return s.status();
  Query q(*this, *s, op);
  q.bind(1, queue_id);
  return q.step();
}

Result<DaggerConfig> queue_dagger_config(const std::string& config, const std::string& queue_id) {
  auto kv = parse_key_values(config, "the config of queue " + queue_id);
  if (!kv.ok()) return corrupt(kv.status().message());
  auto d = DaggerConfig::from_key_values(*kv);
  if (!d.ok()) return corrupt("the config of queue " + queue_id + ": " + d.status().message());
  return d;
}

namespace {

// A dependency as settle_dependents reads it.
struct Dependency {
  std::string state, last_error;
  float best_f1 = 0;
};

// One queued dependent of it, with its queue's config.
struct Dependent {
  std::string job_id, queue_id, config;
  JobKind kind = JobKind::kSpecialist;
};

// Why `d` cannot run on its dependency `dep_id` as it ended, or "" when it can.
Result<std::string> skip_reason(const Dependent& d, const std::string& dep_id, const Dependency& dep) {
  const std::string what = d.kind == JobKind::kDagger ? "expert " : "dependency ";
  if (dep.state != kSucceeded)
    return what + dep_id + " ended " + dep.state + (dep.last_error.empty() ? "" : " (" + dep.last_error + ")");
  if (d.kind != JobKind::kDagger) return std::string();
  auto floor = queue_dagger_config(d.config, d.queue_id);
  if (!floor.ok()) return floor.status();
  if (!(dep.best_f1 < static_cast<float>(floor->min_expert_f1))) return std::string();
  char buf[160];
  std::snprintf(buf, sizeof buf, " F1 %.3f below dagger.min_expert_f1 %g", static_cast<double>(dep.best_f1),
                floor->min_expert_f1);
  return what + dep_id + buf;
}

}  // namespace

Result<int> Conn::settle_dependents(const std::string& job_id, std::string_view op) {
  Dependency dep;
  {
    static const std::string kSql = "SELECT state, last_error, best_f1 FROM jobs WHERE job_id = ?1";
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, job_id);
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return 0;
    dep = {q.text(0), q.text(1), q.f32(2)};
  }
  if (dep.state == kQueued || dep.state == kLeased) return 0;
  std::vector<Dependent> dependents;
  {
    static const std::string kSql =
        "SELECT d.job_id, d.queue_id, q.config, d.kind FROM jobs d JOIN queues q ON q.queue_id = d.queue_id "
        "WHERE d.depends_on = ?1 AND d.state = 'queued' ORDER BY d.seq";
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    Query q(*this, *s, op);
    q.bind(1, job_id);
    for (;;) {
      auto row = q.step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      dependents.push_back({q.text(0), q.text(1), q.text(2), static_cast<JobKind>(q.u32(3))});
    }
  }
  int skipped = 0;
  for (const Dependent& d : dependents) {
    auto reason = skip_reason(d, job_id, dep);
    if (!reason.ok()) return reason.status();
    if (reason->empty()) continue;
    static const std::string kSql = "UPDATE jobs SET state = 'skipped', last_error = ?2 WHERE job_id = ?1";
    auto s = prepare(kSql, op);
    if (!s.ok()) return s.status();
    {
      Query q(*this, *s, op);
      q.bind(1, d.job_id).bind(2, *reason);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    PIANOLA_RETURN_IF_ERROR(add_error(d.job_id, *reason, op));
    ++skipped;
    auto more = settle_dependents(d.job_id, op);  // a skipped job's own dependents
    if (!more.ok()) return more.status();
    skipped += *more;
  }
  return skipped;
}

}  // namespace store_internal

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

}  // namespace pianola::scheduler
