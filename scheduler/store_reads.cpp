// Reads: jobs, one job, a song, and the job counts of every queue.
#include <utility>

#include "scheduler/store_internal.h"

namespace pianola::scheduler {

using store_internal::kVisibleJob;
using store_internal::Query;
using store_internal::Transaction;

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
  auto s = store_internal::decode_song(q.blob(0));
  if (!s)
    return corrupt("scheduler store " + path_ + ": song '" + song_id + "' of queue '" + queue_id +
                   "' does not decode (damaged database?)");
  return std::move(*s);
}

Result<std::vector<QueueCounts>> Store::queue_counts() {
  static const std::string kSql = R"sql(
SELECT q.queue_id, q.request_id, q.client, q.priority, q.collect,
       COUNT(CASE WHEN j.state = 'queued' THEN 1 END), COUNT(CASE WHEN j.state = 'leased' THEN 1 END),
       COUNT(CASE WHEN j.state = 'succeeded' THEN 1 END), COUNT(CASE WHEN j.state = 'failed' THEN 1 END),
       COUNT(CASE WHEN j.state = 'cancelled' THEN 1 END), COUNT(CASE WHEN j.state = 'below_target' THEN 1 END),
       COUNT(CASE WHEN j.state = 'skipped' THEN 1 END)
FROM queues q LEFT JOIN jobs j ON j.queue_id = q.queue_id WHERE q.staged = 0 GROUP BY q.seq ORDER BY q.seq)sql";
  auto st = impl_->prepare(kSql, "queue_counts");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "queue_counts");
  std::vector<QueueCounts> out;
  for (;;) {
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return out;
    QueueCounts c;
    c.queue_id = q.text(0);
    c.request_id = q.text(1);
    c.client = q.text(2);
    c.priority = q.i32(3);
    c.collect = q.i64(4) != 0;
    c.queued = q.u32(5);
    c.leased = q.u32(6);
    c.succeeded = q.u32(7);
    c.failed = q.u32(8);
    c.cancelled = q.u32(9);
    c.below_target = q.u32(10);
    c.skipped = q.u32(11);
    out.push_back(std::move(c));
  }
}

Result<std::string> Store::queue_config(const std::string& queue_id) {
  static const std::string kSql = "SELECT config FROM queues WHERE queue_id = ?1 AND staged = 0";
  auto st = impl_->prepare(kSql, "queue_config");
  if (!st.ok()) return st.status();
  Query q(*impl_, *st, "queue_config");
  q.bind(1, queue_id);
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return not_found("scheduler store " + path_ + ": no queue '" + queue_id + "'");
  return q.text(0);
}

}  // namespace pianola::scheduler
