// Submissions: songs cut into clips (prepare), stored as a queue of jobs in one or several parts
// (submit, submit_part), the remains of unfinished parts (discard_staged), and extra jobs (add_job).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>
#include <utility>

#include "common/checkpoint/archive.h"
#include "common/music/trajectory.h"
#include "scheduler/store_internal.h"

namespace pianola::scheduler {
namespace {

using store_internal::Conn;
using store_internal::Query;
using store_internal::Transaction;

// A queue's collection settings: dagger jobs only after specialists (a dagger job needs its expert),
// and a config of dagger.* keys that DaggerConfig accepts, without the expert (each job's own).
Status validate_collection(const QueueSubmission& s, const std::string& where) {
  if (s.kind == JobKind::kDagger)
    return invalid_argument(where + ": a dagger job needs its expert: submit the songs as specialist jobs with " +
                            "collect (pianola submit --collect), and each clip's dagger job follows its specialist");
  if (s.collect && s.kind != JobKind::kSpecialist)
    return invalid_argument(where + ": collect follows specialist jobs; this queue's kind is " + kind_name(s.kind));
  if (s.config.empty()) return {};
  if (!s.collect)
    return invalid_argument(where + ": a config (dagger.* keys) is for the dagger jobs of a queue with collect");
  auto kv = parse_key_values(s.config, where + ": config");
  if (!kv.ok()) return kv.status();
  for (const auto& [k, v] : *kv) {
    if (k.rfind("dagger.", 0) != 0)
      return invalid_argument(where + ": config key '" + k + "': a queue's config holds dagger.* keys only");
    if (k == "dagger.expert_job")
      return invalid_argument(where + ": config key 'dagger.expert_job': the scheduler names each dagger job's expert");
  }
  auto d = DaggerConfig::from_key_values(*kv);
  return d.ok() ? Status{} : d.status().with_context(where + ": config");
}

// The checks of a submission's first part: ids present and distinct, target finite, and `p` made
// by prepare() from its own submission.
Status validate(const PreparedSubmission& p, const std::string& path, const std::string& where) {
  const QueueSubmission& s = p.submission;
  if (s.request_id.empty()) return invalid_argument("scheduler store " + path + ": submit: empty request_id");
  if (s.songs.empty()) return invalid_argument(where + ": no songs");
  std::set<std::string> ids;
  for (const Song& song : s.songs) {
    if (song.song_id.empty()) return invalid_argument(where + ": a song (source '" + song.source + "') has no song_id");
    if (!ids.insert(song.song_id).second) return invalid_argument(where + ": song_id '" + song.song_id + "' repeats");
  }
  if (!std::isfinite(s.target_f1)) return invalid_argument(where + ": target_f1 is not finite");
  PIANOLA_RETURN_IF_ERROR(validate_collection(s, where));
  for (size_t i = 0; i < p.accepted.size(); ++i)  // prepare() made it from this very submission
    PIANOLA_CHECK(p.accepted[i].song < s.songs.size() && (i == 0 || p.accepted[i - 1].song < p.accepted[i].song),
                  "a PreparedSubmission that prepare() did not make");
  return {};
}

// A repeat of an earlier request id: its original result (queue id, counts, rejections) with
// duplicate = true, or nullopt for a new request id. kUnavailable while the earlier copy is staged.
Result<std::optional<SubmitResult>> find_repeat(Conn& conn, const std::string& request_id, const std::string& where) {
  SubmitResult out;
  bool staged = false;
  {
    static const std::string kSql =
        "SELECT queue_id, songs_accepted, jobs_created, staged FROM queues WHERE request_id = ?1";
    auto st = conn.prepare(kSql, "submit (looking up request_id)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "submit (looking up request_id)");
    q.bind(1, request_id);
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) return std::optional<SubmitResult>();
    out.queue_id = q.text(0);
    out.songs_accepted = q.u32(1);
    out.jobs_created = q.u32(2);
    out.duplicate = true;
    staged = q.i64(3) != 0;
  }
  if (staged)
    return unavailable(where + ": an earlier copy of this request is still being stored (queue " + out.queue_id +
                       "); its reply answers this one");
  static const std::string kSql = "SELECT source, reason FROM rejections WHERE queue_id = ?1 ORDER BY rowid";
  auto st = conn.prepare(kSql, "submit (reading rejections)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "submit (reading rejections)");
  q.bind(1, out.queue_id);
  for (;;) {
    auto row = q.step();
    if (!row.ok()) return row.status();
    if (!*row) break;
    out.rejected.push_back({q.text(0), q.text(1)});
  }
  return std::optional<SubmitResult>(std::move(out));
}

// Numbers and inserts the queue of `out` (staged until its last job is stored: no other call sees
// the queue or its jobs before) with its rejections; sets out.queue_id.
Status insert_queue(Conn& conn, const QueueSubmission& s, double now_unix_s, SubmitResult& out) {
  int64_t seq = 0;
  {
    static const std::string kSql = "SELECT COALESCE(MAX(seq), 0) + 1 FROM queues";
    auto st = conn.prepare(kSql, "submit (numbering the queue)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "submit (numbering the queue)");
    auto row = q.step();
    if (!row.ok()) return row.status();
    seq = q.i64(0);
  }
  char id[32];
  std::snprintf(id, sizeof id, "q%06lld", static_cast<long long>(seq));
  out.queue_id = id;
  {
    static const std::string kSql =
        "INSERT INTO queues (seq, queue_id, request_id, client, kind, priority, target_f1, step_budget, "
        "songs_accepted, jobs_created, created_unix_s, staged, collect, config) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, 1, ?12, ?13)";
    auto st = conn.prepare(kSql, "submit (inserting the queue)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "submit (inserting the queue)");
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
        .bind(11, now_unix_s)
        .bind(12, static_cast<int64_t>(s.collect ? 1 : 0))
        .bind(13, s.config);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  for (const SongRejection& r : out.rejected) {
    static const std::string kSql = "INSERT INTO rejections (queue_id, source, reason) VALUES (?1, ?2, ?3)";
    auto st = conn.prepare(kSql, "submit (inserting a rejection)");
    if (!st.ok()) return st.status();
    Query q(conn, *st, "submit (inserting a rejection)");
    q.bind(1, out.queue_id).bind(2, r.source).bind(3, r.reason);
    PIANOLA_RETURN_IF_ERROR(q.run());
  }
  return {};
}

// How many clips (specialist jobs) a prepared submission has, and how many jobs in all (twice as
// many with collect: a dagger job per clip).
uint32_t clip_count(const PreparedSubmission& p) {
  uint32_t n = 0;
  for (const auto& a : p.accepted) n += static_cast<uint32_t>(a.clips.size());
  return n;
}
uint32_t job_total(const PreparedSubmission& p) { return clip_count(p) * (p.submission.collect ? 2 : 1); }

// Stores jobs [from, to) of the submission in queue `queue_id`: numbers 0 .. clips-1 are the clip
// jobs, numbered across its songs in order (a song, and its blob, is stored with its first clip);
// with collect, numbers clips .. 2 clips-1 are the dagger jobs of the clip jobs in the same order,
// each depending on its clip's job (stored in this part or an earlier one: a lower number).
class JobWriter {
 public:
  JobWriter(Conn& conn, const PreparedSubmission& p, const std::string& queue_id)
      : conn_(conn), p_(p), queue_id_(queue_id) {}

  Status write(uint32_t from, uint32_t to) {
    PIANOLA_RETURN_IF_ERROR(prepare_statements());
    uint32_t n = 0;  // number of the first job of the song at hand
    for (const auto& a : p_.accepted) {
      const uint32_t count = static_cast<uint32_t>(a.clips.size());
      if (n + count <= from || n >= to) {
        n += count;
        continue;
      }
      if (n >= from) PIANOLA_RETURN_IF_ERROR(insert_song(a));
      for (uint32_t k = std::max(from, n) - n; k < count && n + k < to; ++k)
        PIANOLA_RETURN_IF_ERROR(insert_clip_job(a.clips[k], n + k));
      n += count;
    }
    if (p_.submission.collect && to > n) PIANOLA_RETURN_IF_ERROR(write_dagger_jobs(std::max(from, n) - n, to - n));
    return {};
  }

 private:
  Status prepare_statements() {
    static const std::string kSongSql =
        "INSERT INTO songs (queue_id, song_id, title, source, num_steps, data) VALUES (?1, ?2, ?3, ?4, ?5, ?6)";
    static const std::string kClipSql =
        "INSERT INTO clips (queue_id, song_id, clip_index, start_step, num_steps) VALUES (?1, ?2, ?3, ?4, ?5)";
    static const std::string kJobSql =
        "INSERT INTO jobs (job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, "
        "state, target_f1, step_budget) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'queued', ?9, ?10)";
    auto song_st = conn_.prepare(kSongSql, "submit (inserting a song)");
    if (!song_st.ok()) return song_st.status();
    auto clip_st = conn_.prepare(kClipSql, "submit (inserting a clip)");
    if (!clip_st.ok()) return clip_st.status();
    auto job_st = conn_.prepare(kJobSql, "submit (inserting a job)");
    if (!job_st.ok()) return job_st.status();
    static const std::string kDaggerSql =
        "INSERT INTO jobs (job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, "
        "state, depends_on, target_f1, step_budget) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'queued', ?9, ?10, ?11)";
    auto dagger_st = conn_.prepare(kDaggerSql, "submit (inserting a dagger job)");
    if (!dagger_st.ok()) return dagger_st.status();
    song_st_ = *song_st;
    clip_st_ = *clip_st;
    job_st_ = *job_st;
    dagger_st_ = *dagger_st;
    return {};
  }

  Status insert_song(const PreparedSubmission::SongClips& a) {
    const Song& song = p_.submission.songs[a.song];
    Query q(conn_, song_st_, "submit (inserting a song)");
    q.bind(1, queue_id_)
        .bind(2, song.song_id)
        .bind(3, song.title)
        .bind(4, song.source)
        .bind(5, a.num_steps)
        .bind_blob(6, store_internal::encode_song(song));
    return q.run();
  }

  // The dagger jobs of clip jobs [from, to).
  Status write_dagger_jobs(uint32_t from, uint32_t to) {
    auto kv = parse_key_values(p_.submission.config, "config");
    PIANOLA_CHECK(kv.ok(), "a queue config that validate() did not check");
    auto settings = DaggerConfig::from_key_values(*kv);
    PIANOLA_CHECK(settings.ok(), "a queue config that validate() did not check");
    const uint32_t clips = clip_count(p_);
    uint32_t n = 0;
    for (const auto& a : p_.accepted)
      for (const Clip& c : a.clips) {
        if (n >= from && n < to) PIANOLA_RETURN_IF_ERROR(insert_dagger_job(c, n, clips, *settings));
        ++n;
      }
    return {};
  }

  // The dagger job of clip job `clip_job` (number clips + clip_job), depending on it.
  Status insert_dagger_job(const Clip& c, uint32_t clip_job, uint32_t clips, const DaggerConfig& settings) {
    const QueueSubmission& s = p_.submission;
    const uint64_t budget = static_cast<uint64_t>(settings.max_trajectories) * std::max<uint32_t>(1, c.num_steps);
    Query q(conn_, dagger_st_, "submit (inserting a dagger job)");
    q.bind(1, queue_id_ + "-" + std::to_string(clips + clip_job))
        .bind(2, queue_id_)
        .bind(3, static_cast<uint32_t>(JobKind::kDagger))
        .bind(4, s.priority)
        .bind(5, c.song_id)
        .bind(6, c.index)
        .bind(7, c.start_step)
        .bind(8, c.num_steps)
        .bind(9, queue_id_ + "-" + std::to_string(clip_job))
        .bind(10, 0.0f)
        .bind(11, budget);
    return q.run();
  }

  // The clip and job number `number` of the submission on it.
  Status insert_clip_job(const Clip& c, uint32_t number) {
    const QueueSubmission& s = p_.submission;
    {
      Query q(conn_, clip_st_, "submit (inserting a clip)");
      q.bind(1, queue_id_).bind(2, c.song_id).bind(3, c.index).bind(4, c.start_step).bind(5, c.num_steps);
      PIANOLA_RETURN_IF_ERROR(q.run());
    }
    Query q(conn_, job_st_, "submit (inserting a job)");
    q.bind(1, queue_id_ + "-" + std::to_string(number))
        .bind(2, queue_id_)
        .bind(3, static_cast<uint32_t>(s.kind))
        .bind(4, s.priority)
        .bind(5, c.song_id)
        .bind(6, c.index)
        .bind(7, c.start_step)
        .bind(8, c.num_steps)
        .bind(9, s.target_f1)
        .bind(10, s.step_budget);
    return q.run();
  }

  Conn& conn_;
  const PreparedSubmission& p_;
  const std::string& queue_id_;
  sqlite3_stmt* song_st_ = nullptr;
  sqlite3_stmt* clip_st_ = nullptr;
  sqlite3_stmt* job_st_ = nullptr;
  sqlite3_stmt* dagger_st_ = nullptr;
};

// add_job's clip: its start step and step count, kNotFound naming it when the queue has none.
Result<std::pair<uint32_t, uint32_t>> clip_span(Conn& conn, const NewJob& j, const std::string& where) {
  static const std::string kSql =
      "SELECT start_step, num_steps FROM clips WHERE queue_id = ?1 AND song_id = ?2 AND clip_index = ?3";
  auto st = conn.prepare(kSql, "add_job (clip)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "add_job (clip)");
  q.bind(1, j.queue_id).bind(2, j.song_id).bind(3, j.clip_index);
  auto row = q.step();
  if (!row.ok()) return row.status();
  if (!*row) return not_found(where + ": no clip " + std::to_string(j.clip_index) + " of song '" + j.song_id + "'");
  return std::make_pair(q.u32(0), q.u32(1));
}

// How many jobs the queue has: the number of the next one.
Result<uint32_t> job_count(Conn& conn, const std::string& queue_id) {
  static const std::string kSql = "SELECT COUNT(*) FROM jobs WHERE queue_id = ?1";
  auto st = conn.prepare(kSql, "add_job (numbering)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "add_job (numbering)");
  q.bind(1, queue_id);
  auto row = q.step();
  if (!row.ok()) return row.status();
  return q.u32(0);
}

Status insert_job(Conn& conn, const NewJob& j, const std::string& job_id, uint32_t start, uint32_t steps) {
  static const std::string kSql =
      "INSERT INTO jobs (job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, clip_num_steps, "
      "state, depends_on, target_f1, step_budget) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, 'queued', ?9, ?10, ?11)";
  auto st = conn.prepare(kSql, "add_job (insert)");
  if (!st.ok()) return st.status();
  Query q(conn, *st, "add_job (insert)");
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
  return q.run();
}

}  // namespace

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
  if (first) PIANOLA_RETURN_IF_ERROR(validate(p, path_, where));
  const uint32_t total_jobs = job_total(p);

  Impl& impl = *impl_;
  const std::string_view op = "submit";
  Transaction tx(impl);
  PIANOLA_RETURN_IF_ERROR(tx.begin(op));
  SubmitResult out;
  out.queue_id = progress.queue_id;
  out.songs_accepted = static_cast<uint32_t>(p.accepted.size());
  out.jobs_created = total_jobs;
  out.rejected = p.rejected;
  if (first) {
    auto repeat = find_repeat(impl, s.request_id, where);
    if (!repeat.ok()) return repeat.status();
    if (repeat->has_value()) return repeat;  // the transaction rolls back: nothing was written
    if (p.accepted.empty()) {
      std::string reasons;
      for (const SongRejection& r : p.rejected) reasons += "; " + r.source + ": " + r.reason;
      return invalid_argument(where + ": every song was rejected" + reasons);
    }
    PIANOLA_RETURN_IF_ERROR(insert_queue(impl, s, now_unix_s, out));
  }
  const uint32_t from = progress.jobs_stored;
  const uint32_t to = total_jobs - from > max_jobs ? from + max_jobs : total_jobs;
  PIANOLA_RETURN_IF_ERROR(JobWriter(impl, p, out.queue_id).write(from, to));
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
  auto span = clip_span(impl, j, where);
  if (!span.ok()) return span.status();
  if (!j.depends_on.empty()) {
    auto dep = impl.job_state(j.depends_on, "add_job (dependency)");
    if (!dep.ok()) return dep.status();
    if (!dep->has_value()) return not_found(where + ": dependency '" + j.depends_on + "' is not a job");
  }
  auto n = job_count(impl, j.queue_id);
  if (!n.ok()) return n.status();
  const std::string job_id = j.queue_id + "-" + std::to_string(*n);
  PIANOLA_RETURN_IF_ERROR(insert_job(impl, j, job_id, span->first, span->second));
  if (!j.depends_on.empty()) {  // a dependency that has ended already settles the new job now
    auto settled = impl.settle_dependents(j.depends_on, "add_job (settling)");
    if (!settled.ok()) return settled.status();
  }
  PIANOLA_RETURN_IF_ERROR(tx.commit("add_job"));
  return job(job_id);
}

}  // namespace pianola::scheduler
