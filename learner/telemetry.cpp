#include "learner/telemetry.h"

#include <algorithm>
#include <cstdio>

namespace pianola::learner {
namespace {

// The algorithm fields of LearnerTelemetry, by the stat name that fills each.
struct WireField {
  const char* name;
  float LearnerTelemetry::*field;
};
constexpr WireField kWireFields[] = {
    {"critic_loss", &LearnerTelemetry::critic_loss},
    {"actor_loss", &LearnerTelemetry::actor_loss},
    {"q_mean", &LearnerTelemetry::q_mean},
    {"temperature", &LearnerTelemetry::temperature},
};

bool on_wire(const std::string& name) {
  return std::any_of(std::begin(kWireFields), std::end(kWireFields),
                     [&](const WireField& f) { return name == f.name; });
}

}  // namespace

void TelemetryWindow::add(const std::vector<Stat>& stats) {
  for (const Stat& s : stats) {
    auto it = std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.name == s.name; });
    if (it == entries_.end()) {
      entries_.push_back(Entry{s.name, s.reduce});
      it = entries_.end() - 1;
    }
    it->sum += s.value;
    ++it->count;
    it->last = s.value;
  }
  ++updates_;
}

void TelemetryWindow::reset() {
  entries_.clear();
  updates_ = 0;
}

float TelemetryWindow::reduced(const Entry& e) const {
  if (e.reduce == Stat::Reduce::kLast) return e.last;
  return static_cast<float>(e.sum / std::max<double>(1, static_cast<double>(e.count)));
}

float TelemetryWindow::value(const std::string& name) const {
  for (const Entry& e : entries_)
    if (e.name == name) return reduced(e);
  return 0.0f;
}

void TelemetryWindow::fill(LearnerTelemetry& t) const {
  for (const WireField& f : kWireFields) t.*f.field = value(f.name);
}

std::string TelemetryWindow::off_wire_summary() const {
  std::string s;
  for (const Entry& e : entries_) {
    if (on_wire(e.name)) continue;
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", static_cast<double>(reduced(e)));
    s += ", " + e.name + " " + buf;
  }
  return s;
}

void LagMeter::add(uint64_t lag) {
  std::lock_guard lock(mu_);
  sum_ += static_cast<double>(lag);
  ++n_;
}

float LagMeter::take_mean() {
  std::lock_guard lock(mu_);
  const float mean = n_ ? static_cast<float>(sum_ / static_cast<double>(n_)) : 0.0f;
  sum_ = 0, n_ = 0;
  return mean;
}

void EvalTracker::record(const EpisodeStats& e) {
  std::lock_guard lock(mu_);
  if (e.mode == EpisodeMode::kEval) {
    s_.last_eval_f1 = e.f1;
    s_.best_eval_f1 = std::max(s_.best_eval_f1, static_cast<double>(e.f1));
  } else {
    s_.last_return = e.episode_return;
  }
}

EvalTracker::Snapshot EvalTracker::snapshot() const {
  std::lock_guard lock(mu_);
  return s_;
}

bool EvalTracker::reached(double target_f1) const {
  std::lock_guard lock(mu_);
  return target_f1 > 0 && s_.last_eval_f1 >= target_f1;
}

}  // namespace pianola::learner
