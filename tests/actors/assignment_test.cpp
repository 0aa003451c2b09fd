// AssignmentSolver against independent references: brute force over every injective map on small
// matrices, scipy.optimize.linear_sum_assignment (Debian's python3-scipy) on larger ones, plus edge
// cases, reuse of one solver across sizes, and no allocation once warm.
#include "actors/env/assignment.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <new>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

// Counts global allocations made while g_count_allocs is set (the no-allocation-when-warm test).
namespace {
std::atomic<long> g_allocs{0};
thread_local bool g_count_allocs = false;
}  // namespace

// noinline: GCC's -Wmismatched-new-delete otherwise sees malloc/free through the inlined operators.
[[gnu::noinline]] void* operator new(std::size_t n) {
  if (g_count_allocs) ++g_allocs;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace pianola::env {
namespace {

struct Matrix {
  int rows = 0, cols = 0;
  std::vector<double> cost;  // row-major
  double at(int i, int j) const { return cost[static_cast<size_t>(i * cols + j)]; }
};

// Value families: continuous, integer with many ties and zeros, all zero, large mixed sign, and a
// large offset with small differences (cancellation in the potentials).
Matrix random_matrix(std::mt19937_64& rng, int rows, int cols, int family) {
  Matrix m{rows, cols, std::vector<double>(static_cast<size_t>(rows * cols))};
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::uniform_int_distribution<int> small(0, 3);
  std::uniform_int_distribution<int> signed_small(-5, 5);
  for (double& x : m.cost) {
    switch (family) {
      case 0:
        x = -10 + 20 * unit(rng);
        break;
      case 1:
        x = small(rng);
        break;
      case 2:
        x = unit(rng) < 0.7 ? 0.0 : 1.0;
        break;
      case 3:
        x = 0;
        break;
      case 4:
        x = -1e6 + 2e6 * unit(rng);
        break;
      case 5:
        x = signed_small(rng);
        break;
      default:
        x = 1e4 + 1e-3 * small(rng);
        break;
    }
  }
  return m;
}
constexpr int kFamilies = 7;

// Minimum over all injective maps of the smaller side into the larger side.
double brute_force(const Matrix& m) {
  const bool wide = m.rows <= m.cols;
  const int small = std::min(m.rows, m.cols), large = std::max(m.rows, m.cols);
  if (small == 0) return 0;
  std::vector<char> used(static_cast<size_t>(large), 0);
  double best = std::numeric_limits<double>::infinity();
  auto rec = [&](auto&& self, int s, double sum) -> void {
    if (s == small) {
      best = std::min(best, sum);
      return;
    }
    for (int l = 0; l < large; ++l) {
      if (used[static_cast<size_t>(l)]) continue;
      used[static_cast<size_t>(l)] = 1;
      self(self, s + 1, sum + (wide ? m.at(s, l) : m.at(l, s)));
      used[static_cast<size_t>(l)] = 0;
    }
  };
  rec(rec, 0, 0.0);
  return best;
}

// The returned assignment is a valid matching of min(rows, cols) pairs whose cost is total_cost().
void expect_valid(const Matrix& m, std::span<const int> a, double total) {
  ASSERT_EQ(a.size(), static_cast<size_t>(m.rows));
  std::vector<char> used(static_cast<size_t>(m.cols), 0);
  int pairs = 0;
  double sum = 0;
  for (int i = 0; i < m.rows; ++i) {
    const int j = a[static_cast<size_t>(i)];
    if (j == -1) continue;
    ASSERT_GE(j, 0);
    ASSERT_LT(j, m.cols);
    EXPECT_FALSE(used[static_cast<size_t>(j)]) << "column " << j << " used twice";
    used[static_cast<size_t>(j)] = 1;
    ++pairs;
    sum += m.at(i, j);
  }
  EXPECT_EQ(pairs, std::min(m.rows, m.cols));
  EXPECT_EQ(sum, total);  // the solver sums in the same row order
}

// Tolerance for comparing totals: 1e-9 relative to the magnitude of the summed costs.
double tolerance(const Matrix& m, std::span<const int> a) {
  double scale = 1;
  for (int i = 0; i < m.rows; ++i) {
    if (a[static_cast<size_t>(i)] >= 0) scale += std::abs(m.at(i, a[static_cast<size_t>(i)]));
  }
  return 1e-9 * scale;
}

TEST(AssignmentSolver, EmptySides) {
  AssignmentSolver solver;
  const std::vector<double> none;
  auto a = solver.solve(none, 10, 0);
  EXPECT_EQ(a.size(), 10u);
  for (int j : a) EXPECT_EQ(j, -1);
  EXPECT_EQ(solver.total_cost(), 0.0);
  EXPECT_TRUE(solver.solve(none, 0, 7).empty());
  EXPECT_EQ(solver.total_cost(), 0.0);
  EXPECT_TRUE(solver.solve(none, 0, 0).empty());
  EXPECT_EQ(solver.total_cost(), 0.0);
}

TEST(AssignmentSolver, KnownUniqueOptima) {
  AssignmentSolver solver;
  // scipy's docstring example: rows -> [1, 0, 2], total 5 (the only optimum).
  const std::vector<double> square = {4, 1, 3, 2, 0, 5, 3, 2, 2};
  auto a = solver.solve(square, 3, 3);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), (std::vector<int>{1, 0, 2}));
  EXPECT_EQ(solver.total_cost(), 5.0);

  // 2 x 3 and its transpose: the only optimum pairs (0,1) and (1,0), total 4.
  const std::vector<double> wide = {1, 2, 3, 2, 4, 6};
  a = solver.solve(wide, 2, 3);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), (std::vector<int>{1, 0}));
  EXPECT_EQ(solver.total_cost(), 4.0);
  const std::vector<double> tall = {1, 2, 2, 4, 3, 6};
  a = solver.solve(tall, 3, 2);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), (std::vector<int>{1, 0, -1}));
  EXPECT_EQ(solver.total_cost(), 4.0);

  // Negative costs: maximising 1x1 picks the most negative cell.
  const std::vector<double> row = {3, -2, 0.5};
  a = solver.solve(row, 1, 3);
  EXPECT_EQ(a[0], 1);
  EXPECT_EQ(solver.total_cost(), -2.0);

  // Fingertips to keys as in the env: 10 fingers at x = f, 3 keys at x = 2.2, 5.1, 7.9; the
  // nearest fingers 2, 5, 8 are the unique optimum with squared distances.
  std::vector<double> fingers(30);
  const double keys[3] = {2.2, 5.1, 7.9};
  for (int f = 0; f < 10; ++f) {
    for (int k = 0; k < 3; ++k) fingers[static_cast<size_t>(f * 3 + k)] = (f - keys[k]) * (f - keys[k]);
  }
  a = solver.solve(fingers, 10, 3);
  for (int f = 0; f < 10; ++f) EXPECT_EQ(a[static_cast<size_t>(f)], f == 2 ? 0 : f == 5 ? 1 : f == 8 ? 2 : -1);
  EXPECT_NEAR(solver.total_cost(), 0.04 + 0.01 + 0.01, 1e-12);
}

TEST(AssignmentSolver, MatchesBruteForce) {
  std::mt19937_64 rng(20240601);
  std::uniform_int_distribution<int> size(1, 7);
  AssignmentSolver solver;
  int checked = 0;
  for (int n = 0; n < 6000; ++n) {
    const Matrix m = random_matrix(rng, size(rng), size(rng), n % kFamilies);
    const auto a = solver.solve(m.cost, m.rows, m.cols);
    ASSERT_NO_FATAL_FAILURE(expect_valid(m, a, solver.total_cost()));
    const double expected = brute_force(m);
    ASSERT_NEAR(solver.total_cost(), expected, tolerance(m, a))
        << "matrix " << n << " (" << m.rows << " x " << m.cols << ", family " << n % kFamilies << ")";
    ++checked;
  }
  EXPECT_EQ(checked, 6000);
}

TEST(AssignmentSolver, ReuseAcrossSizesMatchesFreshSolver) {
  // One solver through a sequence of shrinking and growing sizes (including empty sides and both
  // orientations) must give exactly what a fresh solver gives, and the brute-force optimum.
  std::mt19937_64 rng(77);
  std::uniform_int_distribution<int> size(0, 7);
  std::uniform_int_distribution<int> big(0, 25);
  AssignmentSolver reused;
  for (int n = 0; n < 3000; ++n) {
    const bool small = n % 3 != 0;
    const int rows = small ? size(rng) : big(rng);
    const int cols = small ? size(rng) : big(rng);
    const Matrix m = random_matrix(rng, rows, cols, n % kFamilies);
    const auto a = reused.solve(m.cost, m.rows, m.cols);
    const std::vector<int> got(a.begin(), a.end());
    ASSERT_NO_FATAL_FAILURE(expect_valid(m, a, reused.total_cost()));
    AssignmentSolver fresh;
    const auto b = fresh.solve(m.cost, m.rows, m.cols);
    EXPECT_EQ(got, std::vector<int>(b.begin(), b.end())) << "matrix " << n;
    EXPECT_EQ(reused.total_cost(), fresh.total_cost());
    if (small) {
      ASSERT_NEAR(reused.total_cost(), brute_force(m), tolerance(m, a)) << "matrix " << n;
    }
  }
}

TEST(AssignmentSolver, WarmSolvesDoNotAllocate) {
  std::mt19937_64 rng(5);
  AssignmentSolver solver;
  // The largest problems of each orientation within 25 x 25 size every buffer.
  for (const auto& [r, c] : {std::pair{25, 25}, std::pair{25, 24}}) {
    const Matrix m = random_matrix(rng, r, c, 0);
    (void)solver.solve(m.cost, m.rows, m.cols);
  }
  // The counter is live: a cold solver allocates its buffers.
  {
    const Matrix m = random_matrix(rng, 10, 5, 0);
    AssignmentSolver cold;
    g_allocs = 0;
    g_count_allocs = true;
    (void)cold.solve(m.cost, m.rows, m.cols);
    g_count_allocs = false;
    EXPECT_GT(g_allocs.load(), 0);
  }
  std::uniform_int_distribution<int> size(0, 25);
  std::vector<Matrix> problems;
  for (int k = 0; k <= 20; ++k) problems.push_back(random_matrix(rng, 10, k, k % kFamilies));
  for (int n = 0; n < 200; ++n) problems.push_back(random_matrix(rng, size(rng), size(rng), n % kFamilies));
  g_allocs = 0;
  g_count_allocs = true;
  for (const Matrix& m : problems) (void)solver.solve(m.cost, m.rows, m.cols);
  g_count_allocs = false;
  EXPECT_EQ(g_allocs.load(), 0);
}

TEST(AssignmentSolverDeathTest, NonFiniteCostIsABug) {
  AssignmentSolver solver;
  const std::vector<double> nan_cost = {1, std::numeric_limits<double>::quiet_NaN()};
  EXPECT_DEATH((void)solver.solve(nan_cost, 1, 2), "non-finite");
  const std::vector<double> inf_cost = {std::numeric_limits<double>::infinity(), 1};
  EXPECT_DEATH((void)solver.solve(inf_cost, 2, 1), "non-finite");
  const std::vector<double> three = {1, 2, 3};
  EXPECT_DEATH((void)solver.solve(three, 2, 2), "rows \\* cols");
}

// Reads each matrix from argv[1] ("count" then per matrix "rows cols v..."), writes each optimal
// total to argv[2], one per line.
constexpr const char* kScipyScript = R"py(
import sys
import numpy as np
from scipy.optimize import linear_sum_assignment
tok = open(sys.argv[1]).read().split()
n, p, out = int(tok[0]), 1, []
for _ in range(n):
    r, c = int(tok[p]), int(tok[p + 1])
    p += 2
    a = np.array([float(t) for t in tok[p:p + r * c]], dtype=np.float64).reshape(r, c)
    p += r * c
    if r == 0 or c == 0:
        out.append(0.0)
        continue
    ri, ci = linear_sum_assignment(a)
    assert len(ri) == min(r, c)
    out.append(float(a[ri, ci].sum()))
with open(sys.argv[2], "w") as f:
    f.write("\n".join(repr(x) for x in out) + "\n")
)py";

TEST(AssignmentSolver, MatchesScipy) {
  if (std::system("/usr/bin/python3 -c 'import scipy.optimize' >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "/usr/bin/python3 cannot import scipy (install python3-scipy)";
  }
  std::mt19937_64 rng(424242);
  std::vector<Matrix> problems;
  std::uniform_int_distribution<int> rows(1, 12), cols(1, 25);
  for (int n = 0; n < 3000; ++n) {
    Matrix m = random_matrix(rng, rows(rng), cols(rng), n % kFamilies);
    if (n % 2 == 1) {  // the tall orientation: up to 25 x 12
      Matrix t{m.cols, m.rows, std::vector<double>(m.cost.size())};
      for (int i = 0; i < m.rows; ++i) {
        for (int j = 0; j < m.cols; ++j) t.cost[static_cast<size_t>(j * m.rows + i)] = m.at(i, j);
      }
      m = std::move(t);
    }
    problems.push_back(std::move(m));
  }
  // The env's shape: 10 fingertips x K active keys.
  for (int k = 0; k <= 20; ++k) {
    for (int family = 0; family < kFamilies; ++family) {
      for (int rep = 0; rep < 4; ++rep) problems.push_back(random_matrix(rng, 10, k, family));
    }
  }

  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const std::string stem = "pianola_lsap_" + std::to_string(::getpid());
  const auto in_path = dir / (stem + "_in.txt");
  const auto out_path = dir / (stem + "_out.txt");
  const auto script_path = dir / (stem + ".py");
  {
    std::ofstream in(in_path);
    in.precision(17);
    in << problems.size() << "\n";
    for (const Matrix& m : problems) {
      in << m.rows << " " << m.cols;
      for (double x : m.cost) in << " " << x;
      in << "\n";
    }
    std::ofstream(script_path) << kScipyScript;
  }
  const std::string cmd = "/usr/bin/python3 " + script_path.string() + " " + in_path.string() + " " + out_path.string();
  const int rc = std::system(cmd.c_str());
  std::vector<double> totals;
  {
    std::ifstream out(out_path);
    for (double x; out >> x;) totals.push_back(x);
  }
  std::filesystem::remove(in_path);
  std::filesystem::remove(out_path);
  std::filesystem::remove(script_path);
  ASSERT_EQ(rc, 0) << cmd;
  ASSERT_EQ(totals.size(), problems.size());

  AssignmentSolver solver;
  for (size_t n = 0; n < problems.size(); ++n) {
    const Matrix& m = problems[n];
    const auto a = solver.solve(m.cost, m.rows, m.cols);
    ASSERT_NO_FATAL_FAILURE(expect_valid(m, a, solver.total_cost()));
    ASSERT_NEAR(solver.total_cost(), totals[n], tolerance(m, a))
        << "matrix " << n << " (" << m.rows << " x " << m.cols << ")";
  }
}

}  // namespace
}  // namespace pianola::env
