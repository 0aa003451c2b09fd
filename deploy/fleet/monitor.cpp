#include "deploy/fleet/monitor.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "common/json.h"

namespace pianola {
namespace {

void push(std::deque<float>& d, float v) {
  d.push_back(v);
  while (d.size() > kHistory) d.pop_front();
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string json_floats(const std::deque<float>& d) {
  std::string out = "[";
  for (size_t i = 0; i < d.size(); ++i) out += (i ? "," : "") + fmt("%.4g", std::isfinite(d[i]) ? d[i] : 0.0f);
  return out + "]";
}

std::string cut(const std::string& s, size_t n) { return s.size() <= n ? s : s.substr(0, n - 1) + "~"; }

}  // namespace

std::string sparkline(const std::deque<float>& values, std::optional<float> lo, std::optional<float> hi) {
  static const char* kBars[] = {"▁", "▂", "▃", "▄", "▅", "▆", "▇", "█"};
  // The values' own range, unless the caller fixed an end.
  float a = std::numeric_limits<float>::infinity(), b = -a;
  for (float v : values)
    if (std::isfinite(v)) a = std::min(a, v), b = std::max(b, v);
  a = lo.value_or(a);
  b = hi.value_or(b);
  std::string out;
  for (float v : values) {
    if (!std::isfinite(v)) {
      out += ' ';
      continue;
    }
    const float t = b > a ? (std::clamp(v, a, b) - a) / (b - a) : 0.5f;
    out += kBars[std::clamp(static_cast<int>(t * 7.0f + 0.5f), 0, 7)];
  }
  return out;
}

const char* sort_name(MonitorSort s) {
  switch (s) {
    case MonitorSort::kJob:
      return "job";
    case MonitorSort::kF1:
      return "F1";
    case MonitorSort::kStepsPerS:
      return "steps/s";
    case MonitorSort::kLag:
      return "lag";
  }
  return "job";
}

void MonitorModel::on(const LearnerTelemetry& t, double now) {
  std::lock_guard lock(mu_);
  Job& j = jobs_[t.job_id];
  j.learner = t;
  j.learner_seen = now;
}

void MonitorModel::on(const ActorTelemetry& t, double now) {
  std::lock_guard lock(mu_);
  actors_[t.actor_id] = Actor{t, now};
  if (!t.job_id.empty()) (void)jobs_[t.job_id];
}

void MonitorModel::on(const EpisodeStats& e, double now) {
  std::lock_guard lock(mu_);
  Job& j = jobs_[e.job_id];
  j.episode_seen = now;
  if (e.mode == EpisodeMode::kEval) {
    ++j.eval_episodes;
    push(j.eval_f1, e.f1);
  } else {
    ++j.episodes;
    push(j.f1, e.f1);
    push(j.returns, e.episode_return);
  }
}

void MonitorModel::on(const SchedulerTelemetry& t, double now) {
  std::lock_guard lock(mu_);
  scheduler_ = t;
  scheduler_seen_ = now;
}

void MonitorModel::on(const Heartbeat& h, double now) {
  std::lock_guard lock(mu_);
  workers_[h.worker_id] = Worker{h.role, h.host, now};
}

void MonitorModel::forget(double now) {
  for (auto it = actors_.begin(); it != actors_.end();)
    it = now - it->second.seen > kForgetS ? actors_.erase(it) : std::next(it);
  for (auto it = workers_.begin(); it != workers_.end();)
    it = now - it->second.seen > kForgetS ? workers_.erase(it) : std::next(it);
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    const double seen = std::max(it->second.learner_seen, it->second.episode_seen);
    const bool has_actor =
        std::any_of(actors_.begin(), actors_.end(), [&](const auto& a) { return a.second.last.job_id == it->first; });
    it = now - seen > kForgetS && !has_actor ? jobs_.erase(it) : std::next(it);
  }
}

double MonitorModel::job_steps_per_s(const std::string& job, double now) const {
  double s = 0;
  for (const auto& [id, a] : actors_)
    if (a.last.job_id == job && now - a.seen < kStaleS) s += a.last.steps_per_s;
  return s;
}

double MonitorModel::job_held(const std::string& job, double now) const {
  double s = 0;
  int n = 0;
  for (const auto& [id, a] : actors_)
    if (a.last.job_id == job && now - a.seen < kStaleS) s += a.last.credit_wait_fraction, ++n;
  return n ? s / n : 0.0;
}

uint32_t MonitorModel::job_actors(const std::string& job, double now) const {
  uint32_t n = 0;
  for (const auto& [id, a] : actors_)
    if (a.last.job_id == job && now - a.seen < kStaleS) ++n;
  return n;
}

std::vector<std::string> MonitorModel::sorted_jobs(MonitorSort sort, double now) const {
  std::vector<std::string> ids;
  for (const auto& [id, j] : jobs_) ids.push_back(id);
  auto key = [&](const std::string& id) -> double {
    const Job& j = jobs_.at(id);
    switch (sort) {
      case MonitorSort::kF1:
        return j.eval_f1.empty() ? (j.f1.empty() ? -1.0 : j.f1.back()) : j.eval_f1.back();
      case MonitorSort::kStepsPerS:
        return job_steps_per_s(id, now);
      case MonitorSort::kLag:
        return j.learner ? j.learner->policy_lag : -1.0;
      case MonitorSort::kJob:
        return 0;
    }
    return 0;
  };
  if (sort != MonitorSort::kJob)
    std::stable_sort(ids.begin(), ids.end(), [&](const auto& a, const auto& b) { return key(a) > key(b); });
  return ids;
}

std::vector<std::string> MonitorModel::jobs(MonitorSort sort, double now) {
  std::lock_guard lock(mu_);
  forget(now);
  return sorted_jobs(sort, now);
}

std::string MonitorModel::render(const MonitorView& view, double now) {
  std::lock_guard lock(mu_);
  forget(now);
  std::string out;
  char line[1024];
  // The scheduler.
  if (scheduler_ && now - scheduler_seen_ < kStaleS) {
    const auto& s = *scheduler_;
    std::snprintf(
        line, sizeof line,
        "scheduler %s: %u queue(s), jobs %u queued, %u running, %u succeeded, %u below target, %u failed, "
        "%u cancelled, %u skipped | %u workers, %u actors, %u collectors placed | %llu grants, %llu expired\n",
        s.scheduler_id.c_str(), s.queues, s.queued, s.leased, s.succeeded, s.below_target, s.failed, s.cancelled,
        s.skipped, s.workers, s.actors, s.collectors, static_cast<unsigned long long>(s.grants),
        static_cast<unsigned long long>(s.expirations));
  } else {
    std::snprintf(line, sizeof line, "scheduler: %s\n",
                  scheduler_ ? "not heard from for a while (stale)" : "none heard from (jobs run without one?)");
  }
  out += line;
  // Jobs.
  std::snprintf(line, sizeof line, "\n%-22s %-8s %9s %7s %13s %8s %6s %6s %5s %5s %7s %6s  %-20s %-20s\n", "JOB",
                "STATE", "ENV_STEPS", "UPD/S", "UPD/STEP", "REPLAY", "ACTORS", "STEP/S", "HELD", "LAG", "IDLE",
                "EVALF1", "F1 (eval)", "RETURN");
  out += line;
  const auto ids = sorted_jobs(view.sort, now);
  for (const auto& id : ids) {
    if (!view.focus.empty() && id != view.focus) continue;
    const Job& j = jobs_.at(id);
    const bool live = j.learner && now - j.learner_seen < kStaleS;
    const LearnerTelemetry l = j.learner.value_or(LearnerTelemetry{});
    const std::string f1_series = sparkline(j.eval_f1.empty() ? j.f1 : j.eval_f1, 0.0f, 1.0f);
    // UPD/STEP: achieved/target, "*" when unthrottled; HELD: the actors' mean share held back.
    const std::string ratio = fmt("%.2f", l.updates_per_insert) + "/" + fmt("%.2f", l.target_updates_per_insert) +
                              (l.held || !j.learner ? "" : "*");
    std::snprintf(line, sizeof line,
                  "%-22s %-8s %9llu %7.1f %13s %8llu %6u %6.0f %4.0f%% %5.1f %6.0f%% %6s  %-20s %-20s\n",
                  cut(id, 22).c_str(), live ? "training" : (j.learner ? "stale" : "no-lrnr"),
                  static_cast<unsigned long long>(l.env_steps), l.updates_per_s, ratio.c_str(),
                  static_cast<unsigned long long>(l.replay_size), job_actors(id, now), job_steps_per_s(id, now),
                  100.0 * job_held(id, now), l.policy_lag, 100.0 * l.idle_fraction,
                  j.eval_f1.empty() ? "-" : fmt("%.3f", j.eval_f1.back()).c_str(), f1_series.c_str(),
                  sparkline(j.returns).c_str());
    out += line;
    if (l.dagger) {  // a DAgger job: its collection under the row
      std::snprintf(line, sizeof line,
                    "  collection: %llu trajectories (%llu expert), %llu recorded; student return %.1f / target %.1f, "
                    "student eval F1 %.3f / target %.3f (expert %.3f)\n",
                    static_cast<unsigned long long>(l.trajectories),
                    static_cast<unsigned long long>(l.expert_trajectories),
                    static_cast<unsigned long long>(l.trajectories_recorded), l.student_return, l.target_return,
                    l.student_eval_f1, l.target_eval_f1, l.expert_f1);
      out += line;
    }
  }
  if (ids.empty()) out += "(no job heard from yet)\n";
  // Actors (of the focused job, or all) and nodes.
  std::map<std::string, std::pair<uint32_t, double>> nodes;  // host -> actors, steps/s
  std::string actor_lines;
  for (const auto& [aid, a] : actors_) {
    if (now - a.seen >= kStaleS) continue;
    auto& n = nodes[a.last.host];
    ++n.first;
    n.second += a.last.steps_per_s;
    if (!view.focus.empty() && a.last.job_id != view.focus) continue;
    std::snprintf(line, sizeof line, "  %-30s %-16s %-22s v%-7llu %7.0f steps/s %7.3f ms/inference %3.0f%% held\n",
                  cut(aid, 30).c_str(), cut(a.last.host, 16).c_str(), cut(a.last.job_id, 22).c_str(),
                  static_cast<unsigned long long>(a.last.policy_version), a.last.steps_per_s, a.last.inference_ms,
                  100.0 * a.last.credit_wait_fraction);
    actor_lines += line;
  }
  if (!view.focus.empty() || actors_.size() <= 16) out += "\nACTORS\n" + actor_lines;
  out += "\nNODES  ";
  for (const auto& [host, n] : nodes)
    out += host + ": " + std::to_string(n.first) + " actors " + fmt("%.0f", n.second) + " steps/s   ";
  out += "\n";
  if (scheduler_ && !scheduler_->recent_failures.empty()) {
    out += "\nRECENT FAILURES\n";
    const auto& f = scheduler_->recent_failures;
    for (size_t i = f.size() > 5 ? f.size() - 5 : 0; i < f.size(); ++i) {
      std::snprintf(line, sizeof line, "  %.0fs ago %s (%s): %s\n", now - f[i].unix_s, f[i].job_id.c_str(),
                    f[i].worker_id.c_str(),
                    cut(f[i].reason, static_cast<size_t>(std::max(20, view.width - 40))).c_str());
      out += line;
    }
  }
  return out;
}

std::string MonitorModel::json(double now) {
  std::lock_guard lock(mu_);
  forget(now);
  std::string out = "{\"unix_s\":" + fmt("%.3f", now) + ",\"scheduler\":";
  if (scheduler_) {
    std::string s = to_json(*scheduler_);
    s.insert(s.size() - 1, ",\"age_s\":" + fmt("%.1f", now - scheduler_seen_));
    out += s;
  } else {
    out += "null";
  }
  out += ",\"jobs\":[";
  bool first = true;
  for (const auto& id : sorted_jobs(MonitorSort::kJob, now)) {
    const Job& j = jobs_.at(id);
    out += (first ? "" : ",") + std::string("{\"job_id\":") + json_quote(id) +
           ",\"learner\":" + (j.learner ? to_json(*j.learner) : std::string("null")) +
           ",\"learner_age_s\":" + (j.learner ? fmt("%.1f", now - j.learner_seen) : std::string("null")) +
           ",\"actors\":" + std::to_string(job_actors(id, now)) +
           ",\"steps_per_s\":" + fmt("%.1f", job_steps_per_s(id, now)) +
           ",\"actors_held\":" + fmt("%.3f", job_held(id, now)) + ",\"episodes\":" + std::to_string(j.episodes) +
           ",\"eval_episodes\":" + std::to_string(j.eval_episodes) + ",\"eval_f1\":" + json_floats(j.eval_f1) +
           ",\"f1\":" + json_floats(j.f1) + ",\"returns\":" + json_floats(j.returns) + "}";
    first = false;
  }
  out += "],\"actors\":[";
  first = true;
  std::map<std::string, std::pair<uint32_t, double>> nodes;
  for (const auto& [aid, a] : actors_) {
    out += (first ? "" : ",") + to_json(a.last);
    out.insert(out.size() - 1, ",\"age_s\":" + fmt("%.1f", now - a.seen));
    first = false;
    if (now - a.seen < kStaleS) {
      auto& n = nodes[a.last.host];
      ++n.first;
      n.second += a.last.steps_per_s;
    }
  }
  out += "],\"nodes\":[";
  first = true;
  for (const auto& [host, n] : nodes) {
    out += (first ? "" : ",") + std::string("{\"host\":") + json_quote(host) +
           ",\"actors\":" + std::to_string(n.first) + ",\"steps_per_s\":" + fmt("%.1f", n.second) + "}";
    first = false;
  }
  out += "],\"workers\":[";
  first = true;
  for (const auto& [id, w] : workers_) {
    out += (first ? "" : ",") + std::string("{\"worker\":") + json_quote(id) +
           ",\"role\":" + json_quote(role_name(w.role)) + ",\"host\":" + json_quote(w.host) +
           ",\"age_s\":" + fmt("%.1f", now - w.seen) + "}";
    first = false;
  }
  return out + "]}";
}

}  // namespace pianola
