// Piano-playing metrics with the reference conventions (RoboPianist evaluation wrapper, sklearn 1.4.2
// `precision_recall_fscore_support(average='binary', zero_division=1)`): per step, P = TP/(TP+FP),
// R = TP/(TP+FN), F1 = 2TP/(2TP+FP+FN), any 0/0 scores 1 (a silent step with nothing pressed scores
// 1 everywhere; a silent step with a wrong press P = 0, R = 1, F1 = 0). The episode metric is the
// unweighted mean over steps. Sustain is scored the same way as a 1-key problem.
#pragma once

#include <bitset>
#include <cstddef>
#include <cstdint>

namespace pianola::env {

struct StepScore {
  double precision = 1;
  double recall = 1;
  double f1 = 1;
};

// One step's score for an N-key problem (N = 88 keys, or 1 for the pedal).
template <std::size_t N>
StepScore score_step(const std::bitset<N>& goal, const std::bitset<N>& pressed) {
  const auto tp = static_cast<double>((goal & pressed).count());
  const auto fp = static_cast<double>((~goal & pressed).count());
  const auto fn = static_cast<double>((goal & ~pressed).count());
  StepScore s;
  s.precision = (tp + fp) == 0 ? 1.0 : tp / (tp + fp);
  s.recall = (tp + fn) == 0 ? 1.0 : tp / (tp + fn);
  s.f1 = (2 * tp + fp + fn) == 0 ? 1.0 : 2 * tp / (2 * tp + fp + fn);
  return s;
}

struct EpisodeMetrics {
  double precision = 0, recall = 0, f1 = 0;
  double sustain_precision = 0, sustain_recall = 0, sustain_f1 = 0;
  int steps = 0;
};

// Accumulates per-step scores over an episode. Empty episodes report all zeros with steps = 0.
class MetricsAccumulator {
 public:
  void reset() { *this = MetricsAccumulator(); }
  template <std::size_t N>
  void add(const std::bitset<N>& goal, const std::bitset<N>& pressed, bool sustain_goal, bool sustain_pressed) {
    const StepScore k = score_step(goal, pressed);
    const StepScore s = score_step(std::bitset<1>(sustain_goal), std::bitset<1>(sustain_pressed));
    sum_.precision += k.precision;
    sum_.recall += k.recall;
    sum_.f1 += k.f1;
    sum_.sustain_precision += s.precision;
    sum_.sustain_recall += s.recall;
    sum_.sustain_f1 += s.f1;
    ++sum_.steps;
  }
  EpisodeMetrics result() const {
    EpisodeMetrics m = sum_;
    if (m.steps == 0) return m;
    const double n = m.steps;
    m.precision /= n, m.recall /= n, m.f1 /= n;
    m.sustain_precision /= n, m.sustain_recall /= n, m.sustain_f1 /= n;
    return m;
  }

 private:
  EpisodeMetrics sum_;
};

}  // namespace pianola::env
