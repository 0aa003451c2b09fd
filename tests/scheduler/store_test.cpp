// The scheduler's durable store on real SQLite files: schema and migration, idempotent and
// crash-safe submission, grant order (priority, fairness, kinds, dependencies), exactly-once grants
// across connections, batches (group commit), leases (renew, expiry, failure limits, retry, cancel),
// and a throughput print.
#include "scheduler/store.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/music/trajectory.h"
#include "scheduler/daemon.h"
#include "scheduler/store_internal.h"

namespace pianola::scheduler {
namespace {

namespace fs = std::filesystem;

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "pianola_store_test_XXXXXX").string();
    PIANOLA_CHECK(::mkdtemp(tmpl.data()) != nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string db(const std::string& name = "scheduler.db") const { return (dir_ / name).string(); }

  static std::unique_ptr<Store> open_ok(const std::string& path, const StoreOptions& options = {}) {
    auto s = Store::open(path, options);
    EXPECT_TRUE(s.ok()) << s.status().message();
    return s.ok() ? std::move(s.value()) : nullptr;
  }

  fs::path dir_;
};

// A song whose trajectory splits into exactly `clips` 550-step clips: one short note at 0 and one
// ending just before the end of the last clip.
Song make_song(const std::string& id, int clips) {
  Song s;
  s.song_id = id;
  s.title = "test " + id;
  s.source = id + ".mid";
  s.stretch = 1.0;
  const double end_s = (550.0 * clips - 10.0) * 0.05;
  s.notes = {{60, 80, 0.0, 0.5}, {64, 70, end_s - 1.0, end_s}};
  s.sustain = {{0.0, 127}, {1.0, 0}};
  return s;
}

QueueSubmission submission(const std::string& request_id, std::vector<Song> songs, int32_t priority = 0,
                           JobKind kind = JobKind::kSpecialist) {
  QueueSubmission q;
  q.request_id = request_id;
  q.client = "test";
  q.kind = kind;
  q.priority = priority;
  q.target_f1 = 0.9f;
  q.step_budget = 1'000'000;
  q.songs = std::move(songs);
  return q;
}

// Grants one job or fails the test.
JobRecord grant_one(Store& s, double now = 100, const std::vector<JobKind>& kinds = {}, double lease_s = 30) {
  auto g = s.grant("w1", kinds, now, lease_s);
  EXPECT_TRUE(g.ok()) << g.status().message();
  EXPECT_TRUE(g.ok() && g->has_value());
  return g.ok() && g->has_value() ? **g : JobRecord{};
}

bool nothing_to_grant(Store& s, const std::vector<JobKind>& kinds = {}) {
  auto g = s.grant("w1", kinds, 100, 30);
  EXPECT_TRUE(g.ok()) << g.status().message();
  return g.ok() && !g->has_value();
}

// Runs one SQL statement on the file directly (outside the Store).
void raw_exec(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  EXPECT_EQ(rc, SQLITE_OK) << (err ? err : "");
  sqlite3_free(err);
  sqlite3_close(db);
}

// ---- schema ------------------------------------------------------------------------------------

TEST_F(StoreTest, CreatesSchemaAndRecordsVersion) {
  auto s = open_ok(db());
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  s.reset();
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db().c_str(), &raw), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(raw, "SELECT MAX(version) FROM schema_version", -1, &st, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(st, 0), kSchemaVersion);
  sqlite3_finalize(st);
  ASSERT_EQ(sqlite3_prepare_v2(raw, "PRAGMA journal_mode", -1, &st, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  sqlite3_close(raw);
}

TEST_F(StoreTest, ReopenKeepsDataAndVersion) {
  {
    auto s = open_ok(db());
    ASSERT_TRUE(s->submit(submission("r1", {make_song("a", 2)})).ok());
  }
  auto s = open_ok(db());
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto jobs = s->jobs();
  ASSERT_TRUE(jobs.ok());
  EXPECT_EQ(jobs->size(), 2u);
}

TEST_F(StoreTest, RefusesNewerSchema) {
  open_ok(db()).reset();
  raw_exec(db(), "INSERT INTO schema_version (version) VALUES (" + std::to_string(kSchemaVersion + 1) + ")");
  auto s = Store::open(db());
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find(db()), std::string::npos) << s.status().message();
  EXPECT_NE(s.status().message().find("newer"), std::string::npos) << s.status().message();
}

TEST_F(StoreTest, RefusesGarbageFileNamingThePath) {
  {
    std::ofstream f(db("garbage.db"), std::ios::binary);
    for (int i = 0; i < 512; ++i) f << "this is not an sqlite database ";
  }
  auto s = Store::open(db("garbage.db"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), ErrorCode::kCorrupt) << s.status().message();
  EXPECT_NE(s.status().message().find(db("garbage.db")), std::string::npos) << s.status().message();
}

TEST_F(StoreTest, RefusesUnopenablePath) {
  auto s = Store::open((dir_ / "no" / "such" / "dir" / "x.db").string());
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("no/such/dir"), std::string::npos) << s.status().message();
}

// ---- submit ------------------------------------------------------------------------------------

TEST_F(StoreTest, SubmitMakesOneSpecialistJobPerClip) {
  auto s = open_ok(db());
  Song empty;
  empty.song_id = "empty";
  empty.source = "empty.mid";
  empty.stretch = 1.0;
  const Song a = make_song("a", 3), b = make_song("b", 1);
  auto r = s->submit(submission("r1", {a, empty, b}, 4), 1234.5);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_FALSE(r->duplicate);
  EXPECT_EQ(r->jobs_created, 4u);
  EXPECT_EQ(r->songs_accepted, 2u);
  ASSERT_EQ(r->rejected.size(), 1u);
  EXPECT_EQ(r->rejected[0].source, "empty.mid");

  auto jobs = s->jobs(r->queue_id);
  ASSERT_TRUE(jobs.ok());
  ASSERT_EQ(jobs->size(), 4u);
  auto traj = music::make_trajectory(a);
  ASSERT_TRUE(traj.ok());
  const auto clips = music::split_clips(*traj, "a");
  ASSERT_EQ(clips.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    const JobRecord& j = (*jobs)[i];
    EXPECT_EQ(j.job_id, r->queue_id + "-" + std::to_string(i));
    EXPECT_EQ(j.kind, JobKind::kSpecialist);
    EXPECT_EQ(j.state, kQueued);
    EXPECT_EQ(j.priority, 4);
    EXPECT_EQ(j.song_id, "a");
    EXPECT_EQ(j.clip_index, clips[i].index);
    EXPECT_EQ(j.clip_start_step, clips[i].start_step);
    EXPECT_EQ(j.clip_num_steps, clips[i].num_steps);
    EXPECT_FLOAT_EQ(j.target_f1, 0.9f);
    EXPECT_EQ(j.step_budget, 1'000'000u);
  }
  EXPECT_EQ((*jobs)[3].song_id, "b");
  auto stored = s->song(r->queue_id, "a");
  ASSERT_TRUE(stored.ok()) << stored.status().message();
  EXPECT_EQ(*stored, a);
  EXPECT_EQ(s->song(r->queue_id, "empty").status().code(), ErrorCode::kNotFound);

  // The same request id again: the original answer, nothing new.
  auto again = s->submit(submission("r1", {a, b, make_song("c", 5)}));
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  EXPECT_EQ(again->queue_id, r->queue_id);
  EXPECT_EQ(again->jobs_created, 4u);
  ASSERT_EQ(again->rejected.size(), 1u);
  EXPECT_EQ(s->jobs()->size(), 4u);
  auto counts = s->queue_counts();
  ASSERT_TRUE(counts.ok());
  ASSERT_EQ(counts->size(), 1u);
  EXPECT_EQ((*counts)[0].queued, 4u);
  EXPECT_EQ((*counts)[0].request_id, "r1");
}

TEST_F(StoreTest, PreparedSubmissionStoresWhatSubmitWould) {
  Song empty;
  empty.song_id = "empty";
  empty.source = "empty.mid";
  empty.stretch = 1.0;
  const QueueSubmission q = submission("r1", {make_song("a", 3), empty, make_song("b", 1)});
  // prepare() needs no Store and no database: the daemon runs it on a thread of its own.
  const PreparedSubmission p = Store::prepare(q);
  EXPECT_EQ(p.submission, q);
  ASSERT_EQ(p.accepted.size(), 2u);
  EXPECT_EQ(p.accepted[0].song, 0u);
  EXPECT_EQ(p.accepted[0].clips.size(), 3u);
  EXPECT_EQ(p.accepted[1].song, 2u);
  ASSERT_EQ(p.rejected.size(), 1u);
  EXPECT_EQ(p.rejected[0].source, "empty.mid");

  auto prepared = open_ok(db("prepared.db"));
  auto direct = open_ok(db("direct.db"));
  auto rp = prepared->submit(p, 10);
  auto rd = direct->submit(q, 10);
  ASSERT_TRUE(rp.ok() && rd.ok());
  EXPECT_EQ(rp->queue_id, rd->queue_id);
  EXPECT_EQ(rp->jobs_created, 4u);
  EXPECT_EQ(rp->songs_accepted, rd->songs_accepted);
  auto jp = prepared->jobs(), jd = direct->jobs();
  ASSERT_TRUE(jp.ok() && jd.ok());
  ASSERT_EQ(jp->size(), jd->size());
  for (size_t i = 0; i < jp->size(); ++i) {
    EXPECT_EQ((*jp)[i].job_id, (*jd)[i].job_id);
    EXPECT_EQ((*jp)[i].song_id, (*jd)[i].song_id);
    EXPECT_EQ((*jp)[i].clip_start_step, (*jd)[i].clip_start_step);
    EXPECT_EQ((*jp)[i].clip_num_steps, (*jd)[i].clip_num_steps);
  }
  // Idempotent on the request id as well, and validated the same way.
  auto again = prepared->submit(Store::prepare(q));
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  EXPECT_EQ(prepared->submit(Store::prepare(submission("", {make_song("a", 1)}))).status().code(),
            ErrorCode::kInvalidArgument);
}

TEST_F(StoreTest, SubmissionInPartsIsInvisibleUntilItsLastPart) {
  const QueueSubmission q = submission("r1", {make_song("a", 3), make_song("b", 1), make_song("c", 3)});
  const PreparedSubmission p = Store::prepare(q);
  auto s = open_ok(db());
  auto other = open_ok(db());
  StagedSubmission progress;
  std::optional<SubmitResult> done;
  int parts = 0;
  while (!done) {
    auto r = s->submit_part(p, progress, 3, 10);
    ASSERT_TRUE(r.ok()) << r.status().message();
    ++parts;
    done = *r;
    if (done) break;
    // Committed, yet invisible to every other call until the last part.
    EXPECT_EQ(progress.jobs_stored, 3u * static_cast<uint32_t>(parts));
    EXPECT_TRUE(other->queue_counts()->empty());
    EXPECT_TRUE(other->jobs()->empty());
    EXPECT_TRUE(other->jobs(progress.queue_id)->empty());
    EXPECT_EQ(other->job(progress.queue_id + "-0").status().code(), ErrorCode::kNotFound);
    EXPECT_TRUE(nothing_to_grant(*other));
    EXPECT_EQ(other->cancel(progress.queue_id).code(), ErrorCode::kNotFound);
    // A repeat of the request meanwhile is told to wait for the first copy's answer.
    EXPECT_EQ(other->submit(q).status().code(), ErrorCode::kUnavailable);
  }
  EXPECT_EQ(parts, 3);  // 7 jobs in parts of 3
  EXPECT_EQ(done->jobs_created, 7u);
  EXPECT_EQ(done->songs_accepted, 3u);
  EXPECT_FALSE(done->duplicate);

  // The same jobs as one submit() makes, now visible everywhere.
  auto direct = open_ok(db("direct.db"));
  ASSERT_TRUE(direct->submit(q, 10).ok());
  auto jp = other->jobs(), jd = direct->jobs();
  ASSERT_TRUE(jp.ok() && jd.ok());
  ASSERT_EQ(jp->size(), 7u);
  ASSERT_EQ(jd->size(), 7u);
  for (size_t i = 0; i < 7; ++i) {
    EXPECT_EQ((*jp)[i].job_id, (*jd)[i].job_id);
    EXPECT_EQ((*jp)[i].song_id, (*jd)[i].song_id);
    EXPECT_EQ((*jp)[i].clip_index, (*jd)[i].clip_index);
    EXPECT_EQ((*jp)[i].clip_start_step, (*jd)[i].clip_start_step);
  }
  for (const char* id : {"a", "b", "c"}) EXPECT_TRUE(other->song(done->queue_id, id).ok()) << id;
  EXPECT_EQ(grant_one(*other).job_id, done->queue_id + "-0");
  auto again = other->submit(q);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  EXPECT_EQ(again->queue_id, done->queue_id);
}

TEST_F(StoreTest, DiscardStagedRemovesAnUnfinishedSubmission) {
  const QueueSubmission q = submission("r1", {make_song("a", 4)});
  auto s = open_ok(db());
  ASSERT_TRUE(s->submit(submission("kept", {make_song("k", 2)})).ok());
  StagedSubmission progress;
  auto first = s->submit_part(Store::prepare(q), progress, 2);
  ASSERT_TRUE(first.ok() && !first->has_value());
  s.reset();  // the process dies between parts
  auto again = open_ok(db());
  auto discarded = again->discard_staged();
  ASSERT_TRUE(discarded.ok()) << discarded.status().message();
  EXPECT_EQ(*discarded, 1);
  EXPECT_EQ(*again->discard_staged(), 0);
  EXPECT_EQ(again->jobs()->size(), 2u);  // the other queue is untouched
  // The request id is free again: the client's resend makes the queue.
  auto r = again->submit(q);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_FALSE(r->duplicate);
  EXPECT_EQ(r->jobs_created, 4u);
  EXPECT_EQ(again->jobs(r->queue_id)->size(), 4u);
}

TEST_F(StoreTest, MigratesAVersion1Database) {
  {
    auto s = open_ok(db());
    ASSERT_TRUE(s->submit(submission("r1", {make_song("a", 2)})).ok());
  }
  // What version 1 looked like: no staged column (nor version 4's), no version 2 row.
  raw_exec(db(),
           "ALTER TABLE queues DROP COLUMN staged; ALTER TABLE queues DROP COLUMN collect; "
           "ALTER TABLE queues DROP COLUMN config; DELETE FROM schema_version WHERE version >= 2");
  auto s = open_ok(db());
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto jobs = s->jobs();
  ASSERT_TRUE(jobs.ok()) << jobs.status().message();
  EXPECT_EQ(jobs->size(), 2u);
  EXPECT_EQ(grant_one(*s).state, kLeased);
}

// A version 2 database (the jobs table's CHECK without 'below_target'), built from the version 1
// and 2 migrations with one job and one recorded error: version 3 keeps both, and the new state is
// accepted where version 2 refused it.
TEST_F(StoreTest, MigratesAVersion2DatabaseKeepingJobsAndErrors) {
  const auto migrations = store_internal::migrations();
  ASSERT_GE(migrations.size(), 3u);
  raw_exec(db(),
           std::string(migrations[0].sql) + migrations[1].sql +
               "CREATE TABLE schema_version (version INTEGER NOT NULL PRIMARY KEY, applied_unix_s REAL);"
               "INSERT INTO schema_version (version) VALUES (1), (2);"
               "INSERT INTO queues (seq, queue_id, request_id, client, kind, priority, target_f1, step_budget, "
               "songs_accepted, jobs_created, created_unix_s) VALUES (1, 'q1', 'r1', 't', 0, 0, 0.9, 1000, 1, 1, 0);"
               "INSERT INTO songs VALUES ('q1', 's1', 't', 'src', 550, x'00');"
               "INSERT INTO clips VALUES ('q1', 's1', 0, 0, 550);"
               "INSERT INTO jobs (seq, job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, "
               "clip_num_steps, state, target_f1, step_budget) "
               "VALUES (1, 'q1-0', 'q1', 0, 0, 's1', 0, 0, 550, 'queued', 0.9, 1000);"
               "INSERT INTO job_errors (job_id, reason) VALUES ('q1-0', 'an old error');");
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db().c_str(), &raw), SQLITE_OK);
  EXPECT_NE(sqlite3_exec(raw, "UPDATE jobs SET state = 'below_target'", nullptr, nullptr, nullptr), SQLITE_OK)
      << "version 2's CHECK should refuse the new state";
  sqlite3_close(raw);

  auto s = open_ok(db());
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  JobRecord j = grant_one(*s);
  EXPECT_EQ(j.job_id, "q1-0");
  ASSERT_TRUE(s->progress(j.lease_id, 1000, 0.4f, 2).ok());
  ASSERT_TRUE(s->finish(j.lease_id, JobOutcome::kBelowTarget, "best 0.4 < 0.9").ok());
  auto after = s->job("q1-0");
  ASSERT_TRUE(after.ok()) << after.status().message();
  EXPECT_EQ(after->state, kBelowTarget);
  ASSERT_EQ(after->errors.size(), 2u);
  EXPECT_EQ(after->errors[0], "an old error");
  EXPECT_EQ((*s->queue_counts())[0].below_target, 1u);
}

// A budget spent below the target is its own end state: not succeeded (dependents stay blocked),
// nothing more to grant, and retry() queues it with the queue's budget on top of what it spent,
// resuming its checkpoint.
TEST_F(StoreTest, BelowTargetEndsTheJobAndRetryGivesAnotherBudget) {
  auto s = open_ok(db());
  auto q = s->submit(submission("q", {make_song("a", 1)}));
  ASSERT_TRUE(q.ok()) << q.status().message();
  NewJob dependent;
  dependent.queue_id = q->queue_id;
  dependent.song_id = "a";
  dependent.kind = JobKind::kDagger;
  dependent.depends_on = q->queue_id + "-0";
  dependent.target_f1 = 0;
  dependent.step_budget = 10;
  ASSERT_TRUE(s->add_job(dependent).ok());
  JobRecord j = grant_one(*s, 100, {JobKind::kSpecialist});
  ASSERT_TRUE(s->progress(j.lease_id, 1'000'000, 0.35f, 7).ok());
  ASSERT_TRUE(s->finish(j.lease_id, JobOutcome::kBelowTarget, "best eval F1 0.350 < target 0.900").ok());
  auto after = s->job(j.job_id);
  EXPECT_EQ(after->state, kBelowTarget);
  EXPECT_NE(after->last_error.find("0.350 < target"), std::string::npos) << after->last_error;
  EXPECT_TRUE(nothing_to_grant(*s)) << "neither the job nor its dependent may run";
  const QueueCounts c = (*s->queue_counts())[0];
  EXPECT_EQ(c.below_target, 1u);
  EXPECT_EQ(c.succeeded, 0u);

  ASSERT_TRUE(s->retry(j.job_id).ok());
  auto retried = s->job(j.job_id);
  EXPECT_EQ(retried->state, kQueued);
  EXPECT_EQ(retried->step_budget, 2'000'000u) << "spent 1M + the queue's 1M";
  JobRecord again = grant_one(*s, 100, {JobKind::kSpecialist});
  EXPECT_EQ(again.job_id, j.job_id);
  EXPECT_EQ(again.checkpoint_version, 7u);
}

// ---- collection after training (dagger jobs after specialists) ---------------------------------

QueueSubmission collecting(const std::string& request_id, std::vector<Song> songs, const std::string& config = "") {
  QueueSubmission q = submission(request_id, std::move(songs));
  q.collect = true;
  q.config = config;
  return q;
}

// Finishes a granted specialist with `outcome` after reporting `best_f1`.
void end_specialist(Store& s, const JobRecord& j, float best_f1, JobOutcome outcome, const std::string& reason = "") {
  ASSERT_TRUE(s.progress(j.lease_id, 5000, best_f1, 3).ok());
  ASSERT_TRUE(s.finish(j.lease_id, outcome, reason).ok());
}

// A collecting queue of 3 clips (two songs): 3 specialists q-0..2 in clip order, then their dagger
// jobs q-3..5 on the same clips, each depending on its specialist; stored in parts of 2 jobs (the
// staged path) it is the same and invisible until its last part.
TEST_F(StoreTest, ACollectingQueueHasADaggerJobPerSpecialistDependingOnIt) {
  for (const uint32_t part : {1000u, 2u}) {
    SCOPED_TRACE("parts of " + std::to_string(part));
    auto s = open_ok(db("collect-" + std::to_string(part) + ".db"));
    PreparedSubmission p =
        Store::prepare(collecting("c", {make_song("a", 2), make_song("b", 1)}, "dagger.max_trajectories = 7\n"));
    StagedSubmission progress;
    std::optional<SubmitResult> done;
    for (int calls = 0; !done; ++calls) {
      ASSERT_LT(calls, 10);
      auto r = s->submit_part(p, progress, part, 100);
      ASSERT_TRUE(r.ok()) << r.status().message();
      done = *r;
      if (!done) {
        EXPECT_TRUE(s->jobs()->empty()) << "a staged queue is invisible";
      }
    }
    EXPECT_EQ(done->jobs_created, 6u);
    auto jobs = s->jobs();
    ASSERT_TRUE(jobs.ok());
    ASSERT_EQ(jobs->size(), 6u);
    const std::string q = done->queue_id;
    for (int i = 0; i < 3; ++i) {
      const JobRecord& spec = (*jobs)[i];
      const JobRecord& dagger = (*jobs)[i + 3];
      EXPECT_EQ(spec.job_id, q + "-" + std::to_string(i));
      EXPECT_EQ(spec.kind, JobKind::kSpecialist);
      EXPECT_TRUE(spec.depends_on.empty());
      EXPECT_EQ(dagger.job_id, q + "-" + std::to_string(i + 3));
      EXPECT_EQ(dagger.kind, JobKind::kDagger);
      EXPECT_EQ(dagger.depends_on, spec.job_id);
      EXPECT_EQ(dagger.song_id, spec.song_id);
      EXPECT_EQ(dagger.clip_index, spec.clip_index);
      EXPECT_EQ(dagger.clip_start_step, spec.clip_start_step);
      EXPECT_EQ(dagger.state, kQueued);
      EXPECT_EQ(dagger.target_f1, 0.0f);
      EXPECT_EQ(dagger.step_budget, 7u * spec.clip_num_steps) << "the trajectory budget's steps";
    }
    const QueueCounts c = (*s->queue_counts())[0];
    EXPECT_TRUE(c.collect);
    EXPECT_EQ(c.queued, 6u);
    EXPECT_EQ(*s->queue_config(q), "dagger.max_trajectories = 7\n");
    // No dagger job is grantable before its specialist succeeded.
    EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kDagger}));
    // A repeat is the same queue, nothing new.
    auto again = s->submit(p, 100);
    ASSERT_TRUE(again.ok());
    EXPECT_TRUE(again->duplicate);
    EXPECT_EQ(s->jobs()->size(), 6u);
  }
}

// A specialist that succeeds at or above the floor releases its dagger job, whose grant config
// names it as the expert (with learner.algorithm = bc and the queue's dagger.* keys); one below the
// floor skips it, with the reason; the floor is the queue's dagger.min_expert_f1 (default 0.75).
TEST_F(StoreTest, DaggerJobIsReleasedAboveTheExpertFloorAndSkippedBelowIt) {
  auto s = open_ok(db());
  auto q = s->submit(collecting("c", {make_song("a", 3)}));
  ASSERT_TRUE(q.ok()) << q.status().message();
  const std::string id = q->queue_id;
  JobRecord a = grant_one(*s, 100, {JobKind::kSpecialist});
  JobRecord b = grant_one(*s, 100, {JobKind::kSpecialist});
  JobRecord c = grant_one(*s, 100, {JobKind::kSpecialist});
  end_specialist(*s, a, 0.75f, JobOutcome::kSucceeded);  // at the floor: an expert
  end_specialist(*s, b, 0.62f, JobOutcome::kSucceeded);  // below it: not one
  auto skipped = s->job(id + "-4");
  ASSERT_TRUE(skipped.ok());
  EXPECT_EQ(skipped->state, kSkipped);
  EXPECT_EQ(skipped->last_error, "expert " + id + "-1 F1 0.620 below dagger.min_expert_f1 0.75");
  ASSERT_EQ(skipped->errors.size(), 1u);
  EXPECT_EQ(skipped->errors[0], skipped->last_error);
  EXPECT_EQ(s->job(id + "-5")->state, kQueued) << "c still runs: its dagger job waits";

  JobRecord d = grant_one(*s, 100, {JobKind::kDagger});
  EXPECT_EQ(d.job_id, id + "-3");
  EXPECT_EQ(d.depends_on, a.job_id);
  EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kDagger}));
  auto kv = parse_key_values(job_config(d, {}), "grant");
  ASSERT_TRUE(kv.ok()) << kv.status().message();
  EXPECT_EQ(kv->at("dagger.expert_job"), a.job_id);
  EXPECT_EQ(kv->at("learner.algorithm"), "bc");
  EXPECT_EQ(kv->at("job.target_f1"), "0");
  EXPECT_EQ(kv->at("job.step_budget"), std::to_string(d.step_budget));
  // A specialist's grant carries its targets only.
  EXPECT_EQ(parse_key_values(job_config(c, {}), "grant")->count("dagger.expert_job"), 0u);

  const QueueCounts counts = (*s->queue_counts())[0];
  EXPECT_EQ(counts.skipped, 1u);
  EXPECT_EQ(counts.succeeded, 2u);
  EXPECT_EQ(counts.leased, 2u);
  // A skipped job is not retried by itself: its dependency is what to retry (and it succeeded).
  const Status retry = s->retry(id + "-4");
  EXPECT_EQ(retry.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(retry.message().find("retry its dependency " + b.job_id), std::string::npos) << retry.message();
  EXPECT_EQ(s->cancel(id + "-4").code(), ErrorCode::kInvalidArgument);

  // The queue's own floor, and its dagger.* keys in the grant.
  auto low =
      s->submit(collecting("low", {make_song("b", 1)}, "dagger.min_expert_f1 = 0.5\ndagger.warmup_trajectories = 2\n"));
  ASSERT_TRUE(low.ok()) << low.status().message();
  JobRecord e = grant_one(*s, 100, {JobKind::kSpecialist});
  ASSERT_EQ(e.queue_id, low->queue_id);
  end_specialist(*s, e, 0.62f, JobOutcome::kSucceeded);
  JobRecord f = grant_one(*s, 100, {JobKind::kDagger});
  EXPECT_EQ(f.depends_on, e.job_id);
  auto queue_kv = parse_key_values(*s->queue_config(low->queue_id), "queue");
  ASSERT_TRUE(queue_kv.ok());
  auto fkv = parse_key_values(job_config(f, *queue_kv), "grant");
  ASSERT_TRUE(fkv.ok());
  EXPECT_EQ(fkv->at("dagger.min_expert_f1"), "0.5");
  EXPECT_EQ(fkv->at("dagger.warmup_trajectories"), "2");
  EXPECT_EQ(fkv->at("dagger.expert_job"), e.job_id);
}

// A specialist that ends below its target, fails (max_attempts) or is cancelled never becomes an
// expert: its dagger job is skipped with that reason. Retrying the specialist queues its dagger job
// again, waiting for it.
TEST_F(StoreTest, DaggerJobOfAFailedBelowTargetOrCancelledSpecialistIsSkipped) {
  auto s = open_ok(db(), {.max_attempts = 1});
  auto q = s->submit(collecting("c", {make_song("a", 3)}));
  ASSERT_TRUE(q.ok()) << q.status().message();
  const std::string id = q->queue_id;
  JobRecord below = grant_one(*s, 100, {JobKind::kSpecialist});
  JobRecord failed = grant_one(*s, 100, {JobKind::kSpecialist});
  end_specialist(*s, below, 0.9f, JobOutcome::kBelowTarget, "best eval F1 0.350 < target 0.900");
  end_specialist(*s, failed, 0.9f, JobOutcome::kFailed, "diverged");
  ASSERT_TRUE(s->cancel(id + "-2").ok());
  for (const auto& [dagger, what] :
       {std::pair{id + "-3", id + "-0 ended below_target"}, std::pair{id + "-4", id + "-1 ended failed"},
        std::pair{id + "-5", id + "-2 ended cancelled"}}) {
    auto j = s->job(dagger);
    ASSERT_TRUE(j.ok());
    EXPECT_EQ(j->state, kSkipped) << dagger;
    EXPECT_EQ(j->last_error.rfind("expert " + what, 0), 0u) << j->last_error;
  }
  EXPECT_NE(s->job(id + "-3")->last_error.find("0.350 < target 0.900"), std::string::npos);
  EXPECT_NE(s->job(id + "-4")->last_error.find("diverged"), std::string::npos);
  EXPECT_TRUE(nothing_to_grant(*s));
  EXPECT_EQ((*s->queue_counts())[0].skipped, 3u);

  // Retry one specialist: it and its dagger job are queued again; the dagger job waits for it.
  ASSERT_TRUE(s->retry(below.job_id).ok());
  EXPECT_EQ(s->job(id + "-3")->state, kQueued);
  EXPECT_EQ(s->job(id + "-4")->state, kSkipped);
  EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kDagger}));
  JobRecord again = grant_one(*s, 100, {JobKind::kSpecialist});
  EXPECT_EQ(again.job_id, below.job_id);
  end_specialist(*s, again, 0.9f, JobOutcome::kSucceeded);
  EXPECT_EQ(grant_one(*s, 100, {JobKind::kDagger}).job_id, id + "-3");
  // Retry the queue: the other specialists and their dagger jobs.
  ASSERT_TRUE(s->retry(id).ok());
  EXPECT_EQ(s->job(id + "-4")->state, kQueued);
  EXPECT_EQ(s->job(id + "-5")->state, kQueued);
  EXPECT_EQ((*s->queue_counts())[0].skipped, 0u);
}

TEST_F(StoreTest, CollectSubmissionsAreChecked) {
  auto s = open_ok(db());
  auto refused = [&](QueueSubmission q, const std::string& what) {
    auto r = s->submit(q);
    EXPECT_FALSE(r.ok()) << what;
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(what), std::string::npos) << r.status().message();
  };
  refused(submission("d", {make_song("a", 1)}, 0, JobKind::kDagger), "a dagger job needs its expert");
  QueueSubmission eval = submission("e", {make_song("a", 1)}, 0, JobKind::kEval);
  eval.collect = true;
  refused(eval, "collect follows specialist jobs");
  QueueSubmission no_collect = submission("n", {make_song("a", 1)});
  no_collect.config = "dagger.max_trajectories = 3\n";
  refused(no_collect, "a queue with collect");
  refused(collecting("k", {make_song("a", 1)}, "droq.hidden = 3\n"), "dagger.* keys only");
  refused(collecting("x", {make_song("a", 1)}, "dagger.expert_job = q9-0\n"), "names each dagger job's expert");
  refused(collecting("v", {make_song("a", 1)}, "dagger.min_expert_f1 = 2\n"), "dagger.min_expert_f1");
  refused(collecting("u", {make_song("a", 1)}, "dagger.nope = 1\n"), "dagger.nope");
  EXPECT_TRUE(s->jobs()->empty());
}

// A version 3 database: a specialist that succeeded at F1 0.3 and a dagger job added after it
// (NewJob) that version 3 would have granted, with an error recorded. Version 4 keeps every row,
// its queue gets collect 0 and an empty config, and the dagger job is settled when it would be
// granted: skipped below the default floor, not granted.
TEST_F(StoreTest, MigratesAVersion3DatabaseKeepingRowsAndSettlingDependents) {
  const auto migrations = store_internal::migrations();
  ASSERT_GE(migrations.size(), 4u);
  raw_exec(db(),
           std::string(migrations[0].sql) + migrations[1].sql + migrations[2].sql +
               "CREATE TABLE schema_version (version INTEGER NOT NULL PRIMARY KEY, applied_unix_s REAL);"
               "INSERT INTO schema_version (version) VALUES (1), (2), (3);"
               "INSERT INTO queues (seq, queue_id, request_id, client, kind, priority, target_f1, step_budget, "
               "songs_accepted, jobs_created, created_unix_s) VALUES (1, 'q1', 'r1', 't', 0, 0, 0.9, 1000, 1, 2, 0);"
               "INSERT INTO songs VALUES ('q1', 's1', 't', 'src', 550, x'00');"
               "INSERT INTO clips VALUES ('q1', 's1', 0, 0, 550);"
               "INSERT INTO jobs (seq, job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, "
               "clip_num_steps, state, best_f1, target_f1, step_budget) "
               "VALUES (1, 'q1-0', 'q1', 0, 0, 's1', 0, 0, 550, 'succeeded', 0.3, 0.9, 1000);"
               "INSERT INTO jobs (seq, job_id, queue_id, kind, priority, song_id, clip_index, clip_start_step, "
               "clip_num_steps, state, depends_on, target_f1, step_budget) "
               "VALUES (2, 'q1-1', 'q1', 1, 0, 's1', 0, 0, 550, 'queued', 'q1-0', 0, 1000);"
               "INSERT INTO job_errors (job_id, reason) VALUES ('q1-0', 'an old error');");
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db().c_str(), &raw), SQLITE_OK);
  EXPECT_NE(sqlite3_exec(raw, "UPDATE jobs SET state = 'skipped' WHERE job_id = 'q1-1'", nullptr, nullptr, nullptr),
            SQLITE_OK)
      << "version 3's CHECK should refuse the new state";
  sqlite3_close(raw);

  auto s = open_ok(db());
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->schema_version(), kSchemaVersion);
  auto jobs = s->jobs();
  ASSERT_TRUE(jobs.ok()) << jobs.status().message();
  ASSERT_EQ(jobs->size(), 2u);
  EXPECT_EQ((*jobs)[0].state, kSucceeded);
  EXPECT_EQ((*jobs)[0].best_f1, 0.3f);
  ASSERT_EQ((*jobs)[0].errors.size(), 1u);
  EXPECT_EQ((*jobs)[0].errors[0], "an old error");
  EXPECT_EQ((*jobs)[1].depends_on, "q1-0");
  EXPECT_EQ((*jobs)[1].state, kQueued);
  EXPECT_FALSE((*s->queue_counts())[0].collect);
  EXPECT_EQ(*s->queue_config("q1"), "");
  EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kDagger}));
  auto settled = s->job("q1-1");
  EXPECT_EQ(settled->state, kSkipped);
  EXPECT_EQ(settled->last_error, "expert q1-0 F1 0.300 below dagger.min_expert_f1 0.75");
}

TEST_F(StoreTest, SubmitRejectsBadSubmissions) {
  auto s = open_ok(db());
  EXPECT_EQ(s->submit(submission("", {make_song("a", 1)})).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(s->submit(submission("r", {})).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(s->submit(submission("r", {make_song("a", 1), make_song("a", 1)})).status().code(),
            ErrorCode::kInvalidArgument);
  Song empty;
  empty.song_id = "e";
  empty.stretch = 1;
  auto all_bad = s->submit(submission("r", {empty}));
  EXPECT_EQ(all_bad.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(s->queue_counts()->size(), 0u);
  // Nothing was stored, so the request id is still free.
  auto ok = s->submit(submission("r", {make_song("a", 1)}));
  ASSERT_TRUE(ok.ok());
  EXPECT_FALSE(ok->duplicate);
}

TEST_F(StoreTest, SubmissionSurvivesAKilledProcess) {
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(pipe_fds[0]);
    auto s = Store::open(db());
    if (!s.ok()) ::_exit(2);
    auto r = s.value()->submit(submission("crash", {make_song("a", 7), make_song("b", 2)}));
    if (!r.ok() || r->jobs_created != 9) ::_exit(3);
    const char byte = 1;
    if (::write(pipe_fds[1], &byte, 1) != 1) ::_exit(4);
    for (;;) ::pause();  // never closes the store: killed here
  }
  ::close(pipe_fds[1]);
  char byte = 0;
  ASSERT_EQ(::read(pipe_fds[0], &byte, 1), 1) << "the child failed before submit returned";
  ::close(pipe_fds[0]);
  ASSERT_EQ(::kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));

  auto s = open_ok(db());
  auto jobs = s->jobs();
  ASSERT_TRUE(jobs.ok());
  EXPECT_EQ(jobs->size(), 9u);
  for (const JobRecord& j : *jobs) EXPECT_EQ(j.state, kQueued);
  auto counts = s->queue_counts();
  ASSERT_EQ(counts->size(), 1u);
  EXPECT_EQ((*counts)[0].queued, 9u);
  auto again = s->submit(submission("crash", {make_song("a", 7), make_song("b", 2)}));
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->duplicate);
  EXPECT_TRUE(s->song((*counts)[0].queue_id, "b").ok());
}

TEST_F(StoreTest, SubmissionSurvivesExitWithoutClose) {
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto s = Store::open(db(), {.synchronous = Synchronous::kNormal});
    if (!s.ok()) ::_exit(2);
    auto r = s.value()->submit(submission("exit", {make_song("a", 3)}));
    ::_exit(r.ok() && r->jobs_created == 3 ? 0 : 3);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  auto s = open_ok(db());
  EXPECT_EQ(s->jobs()->size(), 3u);
}

// ---- grant order -------------------------------------------------------------------------------

TEST_F(StoreTest, GrantsHigherPriorityFirst) {
  auto s = open_ok(db());
  auto low = s->submit(submission("low", {make_song("a", 2)}, 0));
  auto high = s->submit(submission("high", {make_song("a", 2)}, 5));
  ASSERT_TRUE(low.ok() && high.ok());
  EXPECT_EQ(grant_one(*s).queue_id, high->queue_id);
  EXPECT_EQ(grant_one(*s).queue_id, high->queue_id);
  EXPECT_EQ(grant_one(*s).queue_id, low->queue_id);
  EXPECT_EQ(grant_one(*s).queue_id, low->queue_id);
  EXPECT_TRUE(nothing_to_grant(*s));
}

TEST_F(StoreTest, AlternatesBetweenQueuesOfEqualPriority) {
  auto s = open_ok(db());
  auto a = s->submit(submission("a", {make_song("a", 3)}));
  auto b = s->submit(submission("b", {make_song("b", 3)}));
  ASSERT_TRUE(a.ok() && b.ok());
  std::vector<std::string> order;
  for (int i = 0; i < 6; ++i) {
    JobRecord j = grant_one(*s);
    order.push_back(j.queue_id);
    if (i < 2) {
      EXPECT_EQ(j.clip_index, 0u);  // oldest job of each queue first
    }
  }
  EXPECT_EQ(order,
            (std::vector<std::string>{a->queue_id, b->queue_id, a->queue_id, b->queue_id, a->queue_id, b->queue_id}));
}

TEST_F(StoreTest, GrantFiltersByKind) {
  auto s = open_ok(db());
  auto spec = s->submit(submission("spec", {make_song("a", 1)}));
  auto eval = s->submit(submission("eval", {make_song("a", 1)}, 0, JobKind::kEval));
  ASSERT_TRUE(spec.ok() && eval.ok());
  EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kDagger}));
  JobRecord j = grant_one(*s, 100, {JobKind::kEval});
  EXPECT_EQ(j.queue_id, eval->queue_id);
  EXPECT_EQ(j.kind, JobKind::kEval);
  EXPECT_TRUE(nothing_to_grant(*s, {JobKind::kEval}));
  EXPECT_EQ(grant_one(*s, 100, {JobKind::kDagger, JobKind::kSpecialist}).queue_id, spec->queue_id);
}

TEST_F(StoreTest, DependentJobWaitsForItsDependency) {
  auto s = open_ok(db());
  auto q = s->submit(submission("q", {make_song("a", 1)}, 0));
  ASSERT_TRUE(q.ok());
  NewJob dagger;
  dagger.queue_id = q->queue_id;
  dagger.kind = JobKind::kDagger;
  dagger.priority = 10;  // higher priority does not help a job whose dependency is not done
  dagger.song_id = "a";
  dagger.clip_index = 0;
  dagger.depends_on = q->queue_id + "-0";
  auto d = s->add_job(dagger);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->depends_on, q->queue_id + "-0");
  EXPECT_EQ(d->job_id, q->queue_id + "-1");

  JobRecord spec = grant_one(*s);
  EXPECT_EQ(spec.job_id, q->queue_id + "-0");
  EXPECT_TRUE(nothing_to_grant(*s));
  ASSERT_TRUE(s->finish(spec.lease_id, JobOutcome::kFailed, "diverged").ok());  // back to queued
  spec = grant_one(*s);
  EXPECT_EQ(spec.job_id, q->queue_id + "-0");
  EXPECT_TRUE(nothing_to_grant(*s));
  ASSERT_TRUE(s->progress(spec.lease_id, 1000, 0.9f, 1).ok());  // an expert above the default floor
  ASSERT_TRUE(s->finish(spec.lease_id, JobOutcome::kSucceeded, "").ok());
  JobRecord next = grant_one(*s);
  EXPECT_EQ(next.job_id, d->job_id);
  EXPECT_EQ(next.kind, JobKind::kDagger);

  dagger.depends_on = "nope";
  EXPECT_EQ(s->add_job(dagger).status().code(), ErrorCode::kNotFound);
  dagger.depends_on = "";
  dagger.clip_index = 9;
  EXPECT_EQ(s->add_job(dagger).status().code(), ErrorCode::kNotFound);
}

TEST_F(StoreTest, ConcurrentStoresGrantEachJobOnce) {
  constexpr int kJobs = 240;
  constexpr int kThreads = 4;
  {
    auto s = open_ok(db());
    ASSERT_TRUE(s->submit(submission("a", {make_song("a", kJobs / 2)})).ok());
    ASSERT_TRUE(s->submit(submission("b", {make_song("b", kJobs / 2)})).ok());
  }
  std::mutex mu;
  std::vector<std::string> granted;
  std::vector<std::string> errors;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      auto s = Store::open(db(), {.synchronous = Synchronous::kNormal});
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(mu);
        errors.push_back(s.status().message());
        return;
      }
      for (;;) {
        auto g = s.value()->grant("w" + std::to_string(t), {}, 100, 30);
        std::lock_guard<std::mutex> lock(mu);
        if (!g.ok()) {
          errors.push_back(g.status().message());
          return;
        }
        if (!g->has_value()) return;
        granted.push_back((*g)->job_id);
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_TRUE(errors.empty()) << errors.front();
  EXPECT_EQ(granted.size(), static_cast<size_t>(kJobs));
  EXPECT_EQ(std::set<std::string>(granted.begin(), granted.end()).size(), static_cast<size_t>(kJobs));
}

// ---- batches (group commit) --------------------------------------------------------------------

TEST_F(StoreTest, BatchCommitsItsCallsTogether) {
  auto s = open_ok(db());
  auto other = open_ok(db());  // a second connection sees only what is committed
  ASSERT_TRUE(s->submit(submission("r1", {make_song("a", 3)})).ok());
  std::vector<std::string> granted;
  const Status st = s->batch([&] {
    for (int i = 0; i < 2; ++i) {
      auto g = s->grant("w" + std::to_string(i), {}, 100, 30);
      if (!g.ok()) return g.status();
      EXPECT_TRUE(g->has_value());
      if (g->has_value()) granted.push_back((*g)->job_id);
    }
    auto seen = other->jobs();
    EXPECT_TRUE(seen.ok());
    for (const auto& j : seen.ok() ? *seen : std::vector<JobRecord>{}) EXPECT_EQ(j.state, kQueued) << j.job_id;
    return Status::success();
  });
  ASSERT_TRUE(st.ok()) << st.message();
  ASSERT_EQ(granted.size(), 2u);
  EXPECT_NE(granted[0], granted[1]);  // the second grant saw the first one inside the batch
  auto after = other->jobs();
  ASSERT_TRUE(after.ok());
  int leased = 0;
  for (const auto& j : *after) leased += j.state == kLeased;
  EXPECT_EQ(leased, 2);
}

TEST_F(StoreTest, FailedCallInABatchUndoesOnlyItself) {
  auto s = open_ok(db());
  ASSERT_TRUE(s->submit(submission("r1", {make_song("a", 2)})).ok());
  const JobRecord a = grant_one(*s);
  const JobRecord b = grant_one(*s);
  // finish(kFailed) updates the job, then records the reason; make the second step fail.
  raw_exec(db(),
           "CREATE TRIGGER boom BEFORE INSERT ON job_errors WHEN NEW.reason LIKE '%boom%' "
           "BEGIN SELECT RAISE(ABORT, 'boom refused'); END");
  Status failed;
  const Status st = s->batch([&] {
    failed = s->finish(a.lease_id, JobOutcome::kFailed, "boom");
    return s->finish(b.lease_id, JobOutcome::kSucceeded, "");
  });
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_FALSE(failed.ok());
  EXPECT_NE(failed.message().find("boom refused"), std::string::npos) << failed.message();
  auto ja = s->job(a.job_id);
  auto jb = s->job(b.job_id);
  ASSERT_TRUE(ja.ok() && jb.ok());
  EXPECT_EQ(ja->state, kLeased);  // the job update of the failed call was undone with it
  EXPECT_EQ(ja->attempts, 0u);
  EXPECT_TRUE(ja->errors.empty());
  EXPECT_EQ(jb->state, kSucceeded);
}

TEST_F(StoreTest, BatchRollsBackEverythingWhenItsBodyFails) {
  auto s = open_ok(db());
  ASSERT_TRUE(s->submit(submission("r1", {make_song("a", 2)})).ok());
  Status nested;
  const Status st = s->batch([&] {
    auto g = s->grant("w1", {}, 100, 30);
    EXPECT_TRUE(g.ok() && g->has_value());
    nested = s->batch([] { return Status::success(); });
    return internal_error("the caller gave up");
  });
  EXPECT_EQ(st.message(), "the caller gave up");
  EXPECT_EQ(nested.code(), ErrorCode::kInvalidArgument);
  auto jobs = s->jobs();
  ASSERT_TRUE(jobs.ok());
  for (const auto& j : *jobs) EXPECT_EQ(j.state, kQueued) << j.job_id;
  // The Store is usable again, in and out of batches.
  EXPECT_TRUE(s->batch([&] { return s->grant("w1", {}, 100, 30).status(); }).ok());
  EXPECT_EQ(grant_one(*s).state, kLeased);
  EXPECT_TRUE(nothing_to_grant(*s));
}

// ---- leases ------------------------------------------------------------------------------------

TEST_F(StoreTest, ExpiredLeaseRequeuesWithCheckpointAndRenewExtends) {
  auto s = open_ok(db());
  ASSERT_TRUE(s->submit(submission("q", {make_song("a", 1)})).ok());
  JobRecord j = grant_one(*s, 100, {}, 10);
  EXPECT_EQ(j.state, kLeased);
  EXPECT_EQ(j.worker_id, "w1");
  EXPECT_DOUBLE_EQ(j.lease_expires_unix_s, 110);
  ASSERT_TRUE(s->progress(j.lease_id, 5000, 0.4f, 7).ok());
  ASSERT_TRUE(s->progress(j.lease_id, 6000, 0.3f, 6).ok());  // f1 and checkpoint never go back
  ASSERT_TRUE(s->renew(j.lease_id, 105, 10).ok());
  auto n = s->expire(112);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 0);                                                       // renewed to 115
  EXPECT_EQ(s->renew(j.lease_id, 116, 10).code(), ErrorCode::kNotFound);  // past its expiry
  n = s->expire(115);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 1);

  auto after = s->job(j.job_id);
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->state, kQueued);
  EXPECT_EQ(after->checkpoint_version, 7u);
  EXPECT_FLOAT_EQ(after->best_f1, 0.4f);
  EXPECT_EQ(after->env_steps, 6000u);
  EXPECT_EQ(after->expirations, 1u);
  EXPECT_EQ(after->attempts, 0u);
  EXPECT_TRUE(after->lease_id.empty());
  ASSERT_EQ(after->errors.size(), 1u);
  EXPECT_NE(after->errors[0].find("expired"), std::string::npos);
  EXPECT_EQ(s->renew(j.lease_id, 100, 10).code(), ErrorCode::kNotFound);
  EXPECT_EQ(s->progress(j.lease_id, 1, 0, 1).code(), ErrorCode::kNotFound);

  JobRecord again = grant_one(*s, 120, {}, 10);
  EXPECT_EQ(again.job_id, j.job_id);
  EXPECT_NE(again.lease_id, j.lease_id);
  EXPECT_EQ(again.checkpoint_version, 7u);  // the next learner resumes here
  EXPECT_EQ(again.leases, 2u);
  EXPECT_EQ(s->finish(j.lease_id, JobOutcome::kSucceeded, "").code(), ErrorCode::kNotFound);  // stale lease
  ASSERT_TRUE(s->finish(again.lease_id, JobOutcome::kSucceeded, "").ok());
  EXPECT_EQ(s->job(j.job_id)->state, kSucceeded);
}

TEST_F(StoreTest, FailsAfterMaxAttemptsKeepingReasonsThenRetry) {
  auto s = open_ok(db(), {.max_attempts = 3});
  ASSERT_TRUE(s->submit(submission("q", {make_song("a", 1)})).ok());
  for (int i = 1; i <= 3; ++i) {
    JobRecord j = grant_one(*s);
    ASSERT_TRUE(s->finish(j.lease_id, JobOutcome::kFailed, "reason " + std::to_string(i)).ok());
    auto after = s->job(j.job_id);
    EXPECT_EQ(after->attempts, static_cast<uint32_t>(i));
    EXPECT_EQ(after->state, i < 3 ? kQueued : kFailed);
  }
  EXPECT_TRUE(nothing_to_grant(*s));
  auto failed = s->jobs();
  ASSERT_EQ(failed->size(), 1u);
  const JobRecord& f = (*failed)[0];
  ASSERT_EQ(f.errors.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_NE(f.errors[i].find("reason " + std::to_string(i + 1)), std::string::npos);
  EXPECT_NE(f.last_error.find("reason 3"), std::string::npos);
  EXPECT_EQ((*s->queue_counts())[0].failed, 1u);

  EXPECT_EQ(s->retry("nope").code(), ErrorCode::kNotFound);
  ASSERT_TRUE(s->retry(f.job_id).ok());
  EXPECT_EQ(s->retry(f.job_id).code(), ErrorCode::kInvalidArgument);  // queued now
  auto retried = s->job(f.job_id);
  EXPECT_EQ(retried->state, kQueued);
  EXPECT_EQ(retried->attempts, 0u);
  EXPECT_EQ(retried->errors.size(), 3u);
  EXPECT_EQ(grant_one(*s).job_id, f.job_id);
}

TEST_F(StoreTest, CancelQueueEndsItsLeasesAndRetryRequeues) {
  auto s = open_ok(db());
  auto q = s->submit(submission("q", {make_song("a", 3)}));
  auto other = s->submit(submission("other", {make_song("b", 1)}, -1));
  ASSERT_TRUE(q.ok() && other.ok());
  JobRecord held = grant_one(*s);
  EXPECT_EQ(held.queue_id, q->queue_id);
  ASSERT_TRUE(s->cancel(q->queue_id).ok());
  EXPECT_EQ(s->renew(held.lease_id, 100, 30).code(), ErrorCode::kNotFound);  // the worker learns to stop
  EXPECT_EQ(grant_one(*s).queue_id, other->queue_id);
  EXPECT_TRUE(nothing_to_grant(*s));
  auto counts = s->queue_counts();
  ASSERT_EQ(counts->size(), 2u);
  EXPECT_EQ((*counts)[0].cancelled, 3u);
  EXPECT_EQ((*counts)[1].leased, 1u);
  EXPECT_EQ(s->cancel("nope").code(), ErrorCode::kNotFound);
  EXPECT_EQ(s->cancel(q->queue_id + "-0").code(), ErrorCode::kInvalidArgument);  // already cancelled

  ASSERT_TRUE(s->retry(q->queue_id).ok());
  EXPECT_EQ((*s->queue_counts())[0].queued, 3u);
  ASSERT_TRUE(s->cancel(q->queue_id + "-1").ok());
  EXPECT_EQ(s->job(q->queue_id + "-1")->state, kCancelled);
  EXPECT_EQ((*s->queue_counts())[0].queued, 2u);
}

TEST_F(StoreTest, WorkerCancelledOutcomeCancelsTheJob) {
  auto s = open_ok(db());
  ASSERT_TRUE(s->submit(submission("q", {make_song("a", 1)})).ok());
  JobRecord j = grant_one(*s);
  ASSERT_TRUE(s->finish(j.lease_id, JobOutcome::kCancelled, "operator stop").ok());
  EXPECT_EQ(s->job(j.job_id)->state, kCancelled);
}

// ---- throughput (printed, not asserted) --------------------------------------------------------

TEST_F(StoreTest, GrantThroughput) {
  // 2,089 jobs: 20 songs of 100 clips and one of 89.
  std::vector<Song> songs;
  for (int i = 0; i < 20; ++i) songs.push_back(make_song("s" + std::to_string(i), 100));
  songs.push_back(make_song("last", 89));
  for (Synchronous sync : {Synchronous::kNormal, Synchronous::kFull}) {
    const char* name = sync == Synchronous::kFull ? "FULL" : "NORMAL";
    const std::string path = db(std::string("throughput_") + name + ".db");
    auto s = open_ok(path, {.synchronous = sync});
    ASSERT_NE(s, nullptr);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = s->submit(submission("bulk", songs));
    ASSERT_TRUE(r.ok()) << r.status().message();
    ASSERT_EQ(r->jobs_created, 2089u);
    const auto t1 = std::chrono::steady_clock::now();
    int granted = 0;
    for (;;) {
      auto g = s->grant("w", {}, 100, 30);
      ASSERT_TRUE(g.ok()) << g.status().message();
      if (!g->has_value()) break;
      ++granted;
    }
    const auto t2 = std::chrono::steady_clock::now();
    EXPECT_EQ(granted, 2089);
    const double submit_s = std::chrono::duration<double>(t1 - t0).count();
    const double grant_s = std::chrono::duration<double>(t2 - t1).count();
    std::printf("[ throughput ] synchronous=%s: submit 2089 jobs %.3f s; %d durable grants in %.3f s = %.0f grants/s\n",
                name, submit_s, granted, grant_s, granted / grant_s);
    // The same grants in batches of 64 (group commit: one fsync per batch).
    ASSERT_TRUE(s->submit(submission("bulk-batched", songs)).ok());
    int batched = 0;
    bool more = true;
    const auto t3 = std::chrono::steady_clock::now();
    while (more) {
      const Status st = s->batch([&] {
        for (int i = 0; i < 64 && more; ++i) {
          auto g = s->grant("w", {}, 100, 30);
          if (!g.ok()) return g.status();
          more = g->has_value();
          batched += more;
        }
        return Status::success();
      });
      ASSERT_TRUE(st.ok()) << st.message();
    }
    const double batched_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t3).count();
    EXPECT_EQ(batched, 2089);
    std::printf("[ throughput ] synchronous=%s: %d durable grants in batches of 64 in %.3f s = %.0f grants/s\n", name,
                batched, batched_s, batched / batched_s);
  }
}

}  // namespace
}  // namespace pianola::scheduler
