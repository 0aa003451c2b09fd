// The store's schema: the migrations that create it and bring an older database up to date.
#include <iterator>

#include "scheduler/store_internal.h"

namespace pianola::scheduler::store_internal {
namespace {

// The migrations, in order: entry i brings a database from version i to version i + 1. A change to
// the schema is a new entry at the end (never an edit of an old one) and kSchemaVersion + 1.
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
    // 3: a job can end below its target F1 (state 'below_target'). SQLite cannot change a CHECK
    // constraint in place, so the table is rebuilt (foreign keys are off while migrations run and
    // checked before they commit).
    {3, R"sql(
CREATE TABLE jobs_v3 (
  seq INTEGER PRIMARY KEY,
  job_id TEXT NOT NULL UNIQUE,
  queue_id TEXT NOT NULL REFERENCES queues(queue_id),
  kind INTEGER NOT NULL,
  priority INTEGER NOT NULL,
  song_id TEXT NOT NULL,
  clip_index INTEGER NOT NULL,
  clip_start_step INTEGER NOT NULL,
  clip_num_steps INTEGER NOT NULL,
  state TEXT NOT NULL CHECK (state IN ('queued', 'leased', 'succeeded', 'below_target', 'failed', 'cancelled')),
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
INSERT INTO jobs_v3 SELECT * FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_v3 RENAME TO jobs;
CREATE INDEX jobs_runnable ON jobs(queue_id, state, priority DESC, seq);
CREATE INDEX jobs_by_expiry ON jobs(lease_expires_unix_s) WHERE state = 'leased';
CREATE INDEX jobs_by_dependency ON jobs(depends_on) WHERE depends_on IS NOT NULL;
)sql"},
    // 4: collection after training. A queue may ask for a dagger job after each specialist
    // (`collect`) with its dagger.* keys (`config`), and a job can end 'skipped': its dependency did
    // not give it a usable expert (ended below its target, failed, was cancelled, or succeeded below
    // dagger.min_expert_f1). The jobs table is rebuilt for the CHECK, as in version 3.
    {4, R"sql(
ALTER TABLE queues ADD COLUMN collect INTEGER NOT NULL DEFAULT 0;
ALTER TABLE queues ADD COLUMN config TEXT NOT NULL DEFAULT '';
CREATE TABLE jobs_v4 (
  seq INTEGER PRIMARY KEY,
  job_id TEXT NOT NULL UNIQUE,
  queue_id TEXT NOT NULL REFERENCES queues(queue_id),
  kind INTEGER NOT NULL,
  priority INTEGER NOT NULL,
  song_id TEXT NOT NULL,
  clip_index INTEGER NOT NULL,
  clip_start_step INTEGER NOT NULL,
  clip_num_steps INTEGER NOT NULL,
  state TEXT NOT NULL
    CHECK (state IN ('queued', 'leased', 'succeeded', 'below_target', 'failed', 'cancelled', 'skipped')),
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
INSERT INTO jobs_v4 SELECT * FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_v4 RENAME TO jobs;
CREATE INDEX jobs_runnable ON jobs(queue_id, state, priority DESC, seq);
CREATE INDEX jobs_by_expiry ON jobs(lease_expires_unix_s) WHERE state = 'leased';
CREATE INDEX jobs_by_dependency ON jobs(depends_on) WHERE depends_on IS NOT NULL;
)sql"},
};
static_assert(std::size(kMigrations) == kSchemaVersion, "one migration per schema version");

}  // namespace

std::span<const Migration> migrations() { return kMigrations; }

}  // namespace pianola::scheduler::store_internal
