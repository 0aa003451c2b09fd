// Piano metrics conventions (metrics.h) by hand-computed cases, and against an independent
// transcription of sklearn 1.4.2's precision_recall_fscore_support(average='binary',
// zero_division=1) on random episodes.
#include "actors/env/metrics.h"

#include <bitset>
#include <initializer_list>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace pianola::env {
namespace {

constexpr size_t kKeys = 88;
using Keys = std::bitset<kKeys>;

Keys keys(std::initializer_list<int> on) {
  Keys k;
  for (int i : on) k.set(static_cast<size_t>(i));
  return k;
}

void expect_score(const StepScore& s, double p, double r, double f1) {
  EXPECT_DOUBLE_EQ(s.precision, p);
  EXPECT_DOUBLE_EQ(s.recall, r);
  EXPECT_DOUBLE_EQ(s.f1, f1);
}

TEST(ScoreStep, ZeroDivisionConventions) {
  {
    SCOPED_TRACE("silent step, nothing pressed");
    expect_score(score_step(keys({}), keys({})), 1, 1, 1);
  }
  {
    SCOPED_TRACE("silent step, a wrong press");
    expect_score(score_step(keys({}), keys({40})), 0, 1, 0);
  }
  {
    SCOPED_TRACE("active step, nothing pressed");
    expect_score(score_step(keys({3, 50}), keys({})), 1, 0, 0);
  }
  {
    SCOPED_TRACE("all keys goal and pressed");
    expect_score(score_step(~Keys(), ~Keys()), 1, 1, 1);
  }
}

TEST(ScoreStep, PartialCases) {
  // tp = 2 (2, 3), fp = 2 (4, 5), fn = 1 (1): P = 2/4, R = 2/3, F1 = 4/7.
  expect_score(score_step(keys({1, 2, 3}), keys({2, 3, 4, 5})), 0.5, 2.0 / 3.0, 4.0 / 7.0);
  // tp = 1, fp = 1, fn = 0: P = 1/2, R = 1, F1 = 2/3.
  expect_score(score_step(keys({10}), keys({10, 11})), 0.5, 1, 2.0 / 3.0);
  // tp = 1, fp = 0, fn = 3: P = 1, R = 1/4, F1 = 2/5.
  expect_score(score_step(keys({0, 1, 2, 3}), keys({0})), 1, 0.25, 0.4);
  // Disjoint non-empty sets: P = R = F1 = 0 (F1 is 0, not the 0/0 value).
  expect_score(score_step(keys({0, 87}), keys({5})), 0, 0, 0);
  // Exact match of two keys at the ends of the range.
  expect_score(score_step(keys({0, 87}), keys({0, 87})), 1, 1, 1);
  // F1 is the harmonic mean of P and R whenever both are positive.
  const StepScore s = score_step(keys({1, 2, 3, 7, 9}), keys({2, 3, 20}));
  EXPECT_DOUBLE_EQ(s.f1, 2 * s.precision * s.recall / (s.precision + s.recall));
}

TEST(ScoreStep, SustainAsOneKey) {
  using S = std::bitset<1>;
  expect_score(score_step(S(0), S(0)), 1, 1, 1);
  expect_score(score_step(S(1), S(1)), 1, 1, 1);
  expect_score(score_step(S(1), S(0)), 1, 0, 0);
  expect_score(score_step(S(0), S(1)), 0, 1, 0);
}

TEST(MetricsAccumulator, EmptyEpisodeIsAllZero) {
  MetricsAccumulator acc;
  const EpisodeMetrics m = acc.result();
  EXPECT_EQ(m.steps, 0);
  EXPECT_EQ(m.precision, 0);
  EXPECT_EQ(m.recall, 0);
  EXPECT_EQ(m.f1, 0);
  EXPECT_EQ(m.sustain_precision, 0);
  EXPECT_EQ(m.sustain_recall, 0);
  EXPECT_EQ(m.sustain_f1, 0);
}

TEST(MetricsAccumulator, UnweightedMeanOverSteps) {
  MetricsAccumulator acc;
  acc.add(keys({}), keys({}), false, false);                  // keys 1,1,1   sustain 1,1,1
  acc.add(keys({3, 50}), keys({}), true, false);              // keys 1,0,0   sustain 1,0,0
  acc.add(keys({1, 2, 3}), keys({2, 3, 4, 5}), false, true);  // keys 1/2,2/3,4/7  sustain 0,1,0
  const EpisodeMetrics m = acc.result();
  EXPECT_EQ(m.steps, 3);
  EXPECT_DOUBLE_EQ(m.precision, (1 + 1 + 0.5) / 3);
  EXPECT_DOUBLE_EQ(m.recall, (1 + 0 + 2.0 / 3.0) / 3);
  EXPECT_DOUBLE_EQ(m.f1, (1 + 0 + 4.0 / 7.0) / 3);
  EXPECT_DOUBLE_EQ(m.sustain_precision, 2.0 / 3);
  EXPECT_DOUBLE_EQ(m.sustain_recall, 2.0 / 3);
  EXPECT_DOUBLE_EQ(m.sustain_f1, 1.0 / 3);

  // result() does not consume; reset() starts a new episode.
  EXPECT_EQ(acc.result().steps, 3);
  acc.reset();
  EXPECT_EQ(acc.result().steps, 0);
  EXPECT_EQ(acc.result().f1, 0);
  acc.add(keys({7}), keys({7}), true, true);
  const EpisodeMetrics one = acc.result();
  EXPECT_EQ(one.steps, 1);
  EXPECT_EQ(one.precision, 1);
  EXPECT_EQ(one.recall, 1);
  EXPECT_EQ(one.f1, 1);
  EXPECT_EQ(one.sustain_f1, 1);
}

// sklearn 1.4.2 precision_recall_fscore_support(y_true, y_pred, average='binary', zero_division=1),
// transcribed on plain 0/1 vectors: the positive-label sums, _prf_divide replacing x/0 by
// zero_division, and the F-beta form (1 + b^2) tp / (b^2 true_sum + pred_sum) with b = 1.
struct Prf {
  double p, r, f;
};
Prf sklearn_binary(const std::vector<int>& y_true, const std::vector<int>& y_pred) {
  constexpr double kZeroDivision = 1;
  constexpr double kBeta2 = 1;
  double tp_sum = 0, pred_sum = 0, true_sum = 0;
  for (size_t i = 0; i < y_true.size(); ++i) {
    if (y_true[i] == 1 && y_pred[i] == 1) tp_sum += 1;
    if (y_pred[i] == 1) pred_sum += 1;
    if (y_true[i] == 1) true_sum += 1;
  }
  auto prf_divide = [&](double num, double den) { return den == 0 ? kZeroDivision : num / den; };
  return {prf_divide(tp_sum, pred_sum), prf_divide(tp_sum, true_sum),
          prf_divide((1 + kBeta2) * tp_sum, kBeta2 * true_sum + pred_sum)};
}

TEST(MetricsAccumulator, MatchesSklearnFormulasOnRandomEpisodes) {
  std::mt19937_64 rng(1234);
  std::uniform_real_distribution<double> unit(0, 1);
  const double densities[] = {0.0, 0.005, 0.03, 0.1, 0.5, 1.0};
  const double errors[] = {0.0, 0.01, 0.1, 0.5};
  std::uniform_int_distribution<int> length(1, 400);
  int steps_checked = 0;
  for (int episode = 0; episode < 200; ++episode) {
    const double density = densities[episode % 6];
    const double error = errors[(episode / 6) % 4];
    MetricsAccumulator acc;
    Prf key_sum{0, 0, 0}, sustain_sum{0, 0, 0};
    const int n = length(rng);
    for (int t = 0; t < n; ++t) {
      Keys goal, pressed;
      std::vector<int> y_true(kKeys), y_pred(kKeys);
      for (size_t k = 0; k < kKeys; ++k) {
        const bool g = unit(rng) < density;
        const bool p = unit(rng) < error ? !g : g;  // pressed follows the goal with some flips
        goal[k] = g;
        pressed[k] = p;
        y_true[k] = g;
        y_pred[k] = p;
      }
      const bool sg = unit(rng) < 0.5;
      const bool sp = unit(rng) < 0.2 ? !sg : sg;

      const Prf want = sklearn_binary(y_true, y_pred);
      const StepScore got = score_step(goal, pressed);
      ASSERT_DOUBLE_EQ(got.precision, want.p) << "episode " << episode << " step " << t;
      ASSERT_DOUBLE_EQ(got.recall, want.r) << "episode " << episode << " step " << t;
      ASSERT_DOUBLE_EQ(got.f1, want.f) << "episode " << episode << " step " << t;
      const Prf want_sustain = sklearn_binary({sg}, {sp});

      acc.add(goal, pressed, sg, sp);
      key_sum = {key_sum.p + want.p, key_sum.r + want.r, key_sum.f + want.f};
      sustain_sum = {sustain_sum.p + want_sustain.p, sustain_sum.r + want_sustain.r, sustain_sum.f + want_sustain.f};
      ++steps_checked;
    }
    const EpisodeMetrics m = acc.result();
    ASSERT_EQ(m.steps, n);
    EXPECT_NEAR(m.precision, key_sum.p / n, 1e-12);
    EXPECT_NEAR(m.recall, key_sum.r / n, 1e-12);
    EXPECT_NEAR(m.f1, key_sum.f / n, 1e-12);
    EXPECT_NEAR(m.sustain_precision, sustain_sum.p / n, 1e-12);
    EXPECT_NEAR(m.sustain_recall, sustain_sum.r / n, 1e-12);
    EXPECT_NEAR(m.sustain_f1, sustain_sum.f / n, 1e-12);
  }
  EXPECT_GT(steps_checked, 10000);
}

}  // namespace
}  // namespace pianola::env
