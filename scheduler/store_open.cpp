// Store::open: the connection, its pragmas, and the schema brought to kSchemaVersion.
#include <utility>

#include "scheduler/store_internal.h"

namespace pianola::scheduler {
namespace {

using store_internal::Conn;
using store_internal::Migration;
using store_internal::Query;
using store_internal::Transaction;

// Opens (creating) the file into conn.db with extended result codes and the busy timeout.
Status connect(Conn& conn, const std::string& path, const StoreOptions& options) {
  sqlite3* raw = nullptr;
  int rc =
      sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  conn.db.reset(raw);
  if (rc != SQLITE_OK) return conn.error(rc, "opening the database");
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, options.busy_timeout_ms);
  return {};
}

// WAL journal, synchronous as asked. Foreign keys are turned on after the migrations (a migration
// that rebuilds a table needs them off; SQLite ignores the pragma inside a transaction).
Status set_pragmas(Conn& conn, const std::string& path, const StoreOptions& options) {
  // journal_mode is the first statement that reads the file: a non-database fails here.
  {
    auto s = conn.prepare("PRAGMA journal_mode = WAL", "setting WAL journal mode");
    if (!s.ok()) return s.status();
    Query q(conn, *s, "setting WAL journal mode");
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row || q.text(0) != "wal")
      return internal_error("scheduler store " + path + ": the database refused WAL journal mode (got '" +
                            (*row ? q.text(0) : std::string()) + "'); is it on a network file system?");
  }
  conn.statements.clear();  // pragmas need not stay prepared
  PIANOLA_RETURN_IF_ERROR(
      conn.exec(options.synchronous == Synchronous::kFull ? "PRAGMA synchronous = FULL" : "PRAGMA synchronous = NORMAL",
                "setting synchronous"));
  return Status::success();
}

// Fails naming the first row whose reference does not resolve (after a migration).
Status check_foreign_keys(Conn& conn, const std::string& path) {
  auto s = conn.prepare("PRAGMA foreign_key_check", "checking foreign keys");
  if (!s.ok()) return s.status();
  Query q(conn, *s, "checking foreign keys");
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return Status::success();
  return corrupt("scheduler store " + path + ": table " + q.text(0) + " row " + std::to_string(q.i64(1)) +
                 " refers to a missing row of " + q.text(2) + " after migrating; restore the database from a backup");
}

// The version recorded in schema_version (0 for a new database), inside the migration's transaction.
Result<int> stored_version(Conn& conn) {
  PIANOLA_RETURN_IF_ERROR(
      conn.exec("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL PRIMARY KEY, applied_unix_s REAL)",
                "creating schema_version"));
  auto s = conn.prepare("SELECT COALESCE(MAX(version), 0) FROM schema_version", "reading schema_version");
  if (!s.ok()) return s.status();
  Query q(conn, *s, "reading schema_version");
  auto row = q.step();
  if (!row.ok()) return row.status();
  return static_cast<int>(q.i64(0));
}

// Runs one migration and records it in schema_version.
Status apply(Conn& conn, const Migration& m) {
  const std::string op = "migrating the schema to version " + std::to_string(m.version);
  PIANOLA_RETURN_IF_ERROR(conn.exec(m.sql, op));
  auto s = conn.prepare(
      "INSERT INTO schema_version (version, applied_unix_s) VALUES (?1, (julianday('now') - 2440587.5) * 86400.0)", op);
  if (!s.ok()) return s.status();
  Query q(conn, *s, op);
  q.bind(1, static_cast<int64_t>(m.version));
  return q.run();
}

// Creates or migrates the schema to kSchemaVersion in one transaction; returns the version.
Result<int> migrate(Conn& conn, const std::string& path) {
  Transaction tx(conn);
  PIANOLA_RETURN_IF_ERROR(tx.begin("migrating the schema"));
  auto stored = stored_version(conn);
  if (!stored.ok()) return stored.status();
  int version = *stored;
  if (version > kSchemaVersion)
    return invalid_argument("scheduler store " + path + ": database schema version " + std::to_string(version) +
                            " is newer than this pianola knows (" + std::to_string(kSchemaVersion) +
                            "); run a newer pianola on it, or pass another --db");
  for (const Migration& m : store_internal::migrations()) {
    if (m.version <= version) continue;
    PIANOLA_RETURN_IF_ERROR(apply(conn, m));
    version = m.version;
  }
  if (version != *stored) PIANOLA_RETURN_IF_ERROR(check_foreign_keys(conn, path));
  PIANOLA_RETURN_IF_ERROR(tx.commit("migrating the schema"));
  return version;
}

}  // namespace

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
  PIANOLA_RETURN_IF_ERROR(connect(impl, path, options));
  PIANOLA_RETURN_IF_ERROR(set_pragmas(impl, path, options));
  auto version = migrate(impl, path);
  if (!version.ok()) return version.status();
  PIANOLA_RETURN_IF_ERROR(impl.exec("PRAGMA foreign_keys = ON", "enabling foreign keys"));
  store->schema_version_ = *version;
  return store;
}

}  // namespace pianola::scheduler
