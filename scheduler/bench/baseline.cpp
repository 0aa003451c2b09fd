#include "scheduler/bench/baseline.h"

#include <chrono>
#include <cstdint>
#include <sqlite3.h>

namespace pianola::scheduler_bench {

using Clock = std::chrono::steady_clock;

Result<double> sqlite_commit_rate(const std::string& path, double seconds) {
  sqlite3* db = nullptr;
  if (sqlite3_open(path.c_str(), &db) != SQLITE_OK) {
    const std::string why = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return internal_error("baseline database " + path + ": " + why);
  }
  auto exec = [&](const char* sql) -> Status {
    char* err = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &err) == SQLITE_OK) return Status::success();
    const std::string why = err ? err : "unknown error";
    sqlite3_free(err);
    return internal_error("baseline database " + path + ": " + sql + ": " + why);
  };
  Status st = exec("PRAGMA journal_mode = WAL");
  if (st.ok()) st = exec("PRAGMA synchronous = FULL");
  if (st.ok()) st = exec("CREATE TABLE t (id INTEGER PRIMARY KEY, v INTEGER NOT NULL); INSERT INTO t VALUES (1, 0)");
  uint64_t commits = 0;
  const auto t0 = Clock::now();
  while (st.ok() && Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    st = exec("BEGIN IMMEDIATE; UPDATE t SET v = v + 1 WHERE id = 1; COMMIT");
    ++commits;
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  sqlite3_close(db);
  if (!st.ok()) return st;
  return static_cast<double>(commits) / dt;
}

}  // namespace pianola::scheduler_bench
