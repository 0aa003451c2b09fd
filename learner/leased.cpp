#include "learner/leased.h"

#include <cstdio>
#include <filesystem>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/log.h"
#include "common/process.h"
#include "common/scheduling/client.h"

namespace pianola::learner {

namespace fs = std::filesystem;

uint64_t ensure_checkpoint(Bus& bus, const std::string& dir, const std::string& job_id, uint64_t version,
                           double pull_timeout_s) {
  const std::string who = "learner " + job_id;
  uint64_t local = 0;
  if (auto path = latest_checkpoint(dir, job_id); path.ok())
    local = checkpoint_file_version(fs::path(*path).filename().string()).value_or(0);
  if (version == 0 || local >= version) return local;
  log_line(LogLevel::kInfo, who,
           "the scheduler has checkpoint v" + std::to_string(version) + ", this node " +
               (local ? "v" + std::to_string(local) : std::string("none")) + ": pulling it over DDS");
  CheckpointManifest m;
  auto bytes = pull_checkpoint(bus, job_id, std::nullopt,
                               std::chrono::milliseconds(static_cast<long long>(pull_timeout_s * 1000)), &m);
  if (!bytes.ok()) {
    log_line(LogLevel::kWarn, who,
             "could not pull checkpoint v" + std::to_string(version) + ": " + bytes.status().message() +
                 (local ? "; resuming the older local v" + std::to_string(local)
                        : "; starting from scratch (is a `pianola ckpt serve` running where it was written?)"));
    return local;
  }
  if (m.version <= local) return local;
  const std::string path = checkpoint_file_path(dir, job_id, m.version);
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  if (Status st = write_file_atomic(path, *bytes); !st.ok()) {
    log_line(LogLevel::kWarn, who, "could not store the pulled checkpoint: " + st.message());
    return local;
  }
  log_line(LogLevel::kInfo, who, "pulled checkpoint v" + std::to_string(m.version) + " from " + m.origin);
  return m.version;
}

Status run_leased_learner(Bus& bus, const LeasedLearnerOptions& o, ShutdownSignal& shutdown) {
  scheduler::LeaseClientOptions co;
  co.worker_id = o.learner_id;
  co.role = WorkerRole::kLearner;
  co.kinds = o.kinds;
  co.host = host_name();
  auto client = scheduler::LeaseClient::create(bus, co);
  if (!client.ok()) return client.status();
  scheduler::LeaseClient& lease = **client;
  const std::string who = "learner " + o.learner_id;
  std::string kinds;
  for (JobKind k : o.kinds) kinds += (kinds.empty() ? "" : ", ") + std::string(kind_name(k));
  log_line(LogLevel::kInfo, who, "asking the scheduler for jobs (" + kinds + ")");
  int64_t done_jobs = 0;
  while (!shutdown.requested() && (o.max_jobs == 0 || done_jobs < o.max_jobs)) {
    auto grant = lease.acquire([&] { return shutdown.requested(); });
    if (!grant) break;
    auto targets = scheduler::job_targets(*grant);
    auto overrides = scheduler::grant_overrides(*grant);
    if (!targets.ok() || !overrides.ok()) {
      (void)lease.finish(JobOutcome::kFailed, (targets.ok() ? overrides.status() : targets.status()).message(), 0, 0,
                         0);
      continue;
    }
    const bool dagger = grant->kind == JobKind::kDagger;
    log_line(LogLevel::kInfo, who,
             "leased " + std::string(dagger ? "dagger job " : "") + grant->job_id + " (lease " + grant->lease_id +
                 (dagger && overrides->count("dagger.expert_job") ? ", expert " + overrides->at("dagger.expert_job")
                                                                  : std::string()) +
                 ", budget " + std::to_string(targets->step_budget) + " env steps" +
                 (grant->resume_checkpoint_version ? ", resuming v" + std::to_string(grant->resume_checkpoint_version)
                                                   : std::string()) +
                 ")");
    const uint64_t have =
        ensure_checkpoint(bus, o.checkpoint_dir, grant->job_id, grant->resume_checkpoint_version, o.pull_timeout_s);
    LearnerOptions lo;
    lo.kind = dagger ? JobKind::kDagger : JobKind::kSpecialist;
    lo.job_id = grant->job_id;
    lo.learner_id = o.learner_id;
    lo.song = grant->song_spec;
    lo.clip_index = grant->clip_spec.index;
    lo.seed = grant->seed;
    lo.checkpoint_dir = o.checkpoint_dir;
    lo.step_budget = targets->step_budget;
    lo.target_f1 = targets->target_f1;
    lo.checkpoint_every_s = o.checkpoint_every_s;
    lo.publish_every_updates = o.publish_every_updates;
    lo.max_policy_lag = o.max_policy_lag;
    lo.keep_checkpoints = o.keep_checkpoints;
    lo.save_replay = o.save_replay;
    lo.config = o.config;
    for (const auto& [k, v] : *overrides) lo.config[k] = v;  // the grant's keys win
    lo.state_dim = o.state_dim;
    lo.action_dim = o.action_dim;
    lo.stop = [&] { return lease.lost(); };
    // best_eval_f1: a dagger job's is its student's (the collectors' evaluation episodes).
    lo.on_progress = [&](const LearnerProgress& p) { lease.report(p.env_steps, p.best_eval_f1, p.checkpoint_version); };
    lease.report(0, 0, have);
    auto report = run_learner(bus, lo, shutdown);
    if (lease.lost()) {
      log_line(LogLevel::kWarn, who, "stopped " + grant->job_id + ": the scheduler revoked its lease");
      lease.drop();
      continue;
    }
    if (!report.ok()) {
      log_line(LogLevel::kWarn, who, grant->job_id + " failed: " + report.status().message());
      (void)lease.finish(JobOutcome::kFailed, report.status().message(), 0, 0, 0);
      continue;
    }
    const auto& r = *report;
    const float f1 = r.dagger ? std::max(r.best_student_eval_f1, static_cast<float>(std::max(0.0, r.best_eval_f1)))
                              : static_cast<float>(std::max(0.0, r.best_eval_f1));
    if (r.reached_target || r.budget_spent) {
      ++done_jobs;
      // A budget spent below the target is not a success (a job with no target succeeds on its budget).
      const bool below = std::string(run_outcome(r)) == "below_target";
      char why[256] = "";
      if (below && r.dagger)
        std::snprintf(why, sizeof why,
                      "student best return %.2f (target %.2f), best eval F1 %.3f (target %.3f; expert %.3f) after %llu "
                      "trajectories",
                      r.best_student_return, r.target_return, static_cast<double>(r.best_student_eval_f1),
                      r.target_f1_dagger, static_cast<double>(r.expert_f1),
                      static_cast<unsigned long long>(r.trajectories));
      else if (below)
        std::snprintf(why, sizeof why, "best eval F1 %.3f < target %.3f after %llu env steps", f1, lo.target_f1,
                      static_cast<unsigned long long>(r.env_steps));
      if (Status st = lease.finish(below ? JobOutcome::kBelowTarget : JobOutcome::kSucceeded, why, f1, r.env_steps,
                                   r.checkpoint_version);
          !st.ok())
        log_line(LogLevel::kWarn, who, "reporting " + grant->job_id + ": " + st.message());
      if (o.on_job_done) o.on_job_done(grant->job_id, r);
    } else {
      (void)lease.finish(JobOutcome::kReleased, "the learner is stopping", f1, r.env_steps, r.checkpoint_version);
    }
  }
  return Status::success();
}

}  // namespace pianola::learner
