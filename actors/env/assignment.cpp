#include "actors/env/assignment.h"

#include <cmath>
#include <cstddef>
#include <limits>

#include "common/status.h"

namespace pianola::env {

std::span<const int> AssignmentSolver::solve(std::span<const double> cost, int rows, int cols) {
  PIANOLA_CHECK(rows >= 0 && cols >= 0, "AssignmentSolver: negative matrix size");
  PIANOLA_CHECK(cost.size() == static_cast<size_t>(rows) * static_cast<size_t>(cols),
                "AssignmentSolver: cost.size() != rows * cols");
  for (const double x : cost) PIANOLA_CHECK(std::isfinite(x), "AssignmentSolver: non-finite cost");

  result_.assign(static_cast<size_t>(rows), -1);
  total_ = 0;
  if (rows == 0 || cols == 0) return result_;

  if (rows <= cols) {
    solve_wide(cost.data(), rows, cols);
    for (int i = 0; i < rows; ++i) result_[static_cast<size_t>(i)] = col4row_[static_cast<size_t>(i)];
  } else {
    // Transpose so the augmentation loop runs over the smaller side (the columns).
    transposed_.resize(cost.size());
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < cols; ++j) {
        transposed_[static_cast<size_t>(j) * static_cast<size_t>(rows) + static_cast<size_t>(i)] =
            cost[static_cast<size_t>(i) * static_cast<size_t>(cols) + static_cast<size_t>(j)];
      }
    }
    solve_wide(transposed_.data(), cols, rows);
    for (int j = 0; j < cols; ++j) result_[static_cast<size_t>(col4row_[static_cast<size_t>(j)])] = j;
  }

  // Summed in original row order from the caller's matrix, so total_cost() equals the sum a caller
  // computes from the returned assignment.
  for (int i = 0; i < rows; ++i) {
    const int j = result_[static_cast<size_t>(i)];
    if (j >= 0) total_ += cost[static_cast<size_t>(i) * static_cast<size_t>(cols) + static_cast<size_t>(j)];
  }
  return result_;
}

void AssignmentSolver::solve_wide(const double* c, int nr, int nc) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const auto snr = static_cast<size_t>(nr);
  const auto snc = static_cast<size_t>(nc);
  u_.assign(snr, 0.0);
  v_.assign(snc, 0.0);
  shortest_.resize(snc);
  path_.resize(snc);
  col4row_.assign(snr, -1);
  row4col_.assign(snc, -1);
  remaining_.resize(snc);
  sr_.resize(snr);
  sc_.resize(snc);

  double* u = u_.data();
  double* v = v_.data();
  double* shortest = shortest_.data();
  int* path = path_.data();
  int* col4row = col4row_.data();
  int* row4col = row4col_.data();
  int* remaining = remaining_.data();
  char* sr = sr_.data();
  char* sc = sc_.data();

  for (int cur_row = 0; cur_row < nr; ++cur_row) {
    // Dijkstra-like search for the shortest augmenting path from cur_row to a free column, in
    // reduced costs c[i][j] - u[i] - v[j] (non-negative by the dual feasibility invariant).
    for (int j = 0; j < nc; ++j) {
      remaining[j] = nc - j - 1;  // scipy's scan order, so ties tend to resolve as scipy does
      shortest[j] = kInf;
      sc[j] = 0;
    }
    for (int i = 0; i < nr; ++i) sr[i] = 0;

    int num_remaining = nc;
    double min_val = 0;
    int sink = -1;
    int i = cur_row;
    while (sink == -1) {
      sr[i] = 1;
      const double* ci = c + static_cast<size_t>(i) * snc;
      const double base = min_val - u[i];
      int index = -1;
      double lowest = kInf;
      for (int it = 0; it < num_remaining; ++it) {
        const int j = remaining[it];
        const double r = base + ci[j] - v[j];
        if (r < shortest[j]) {
          path[j] = i;
          shortest[j] = r;
        }
        // Prefer a free column on ties: it ends the search sooner.
        if (shortest[j] < lowest || (shortest[j] == lowest && row4col[j] == -1)) {
          lowest = shortest[j];
          index = it;
        }
      }
      // With finite costs and nr <= nc a free column is always reachable.
      PIANOLA_CHECK(index >= 0 && lowest < kInf, "AssignmentSolver: no augmenting path");
      min_val = lowest;
      const int j = remaining[index];
      if (row4col[j] == -1) {
        sink = j;
      } else {
        i = row4col[j];
      }
      sc[j] = 1;
      remaining[index] = remaining[--num_remaining];
    }

    // Update the duals so reduced costs stay non-negative and the new path's edges are tight.
    u[cur_row] += min_val;
    for (int r = 0; r < nr; ++r) {
      if (sr[r] && r != cur_row) u[r] += min_val - shortest[col4row[r]];
    }
    for (int j = 0; j < nc; ++j) {
      if (sc[j]) v[j] -= min_val - shortest[j];
    }

    // Augment along the path back from the sink.
    int j = sink;
    while (true) {
      const int r = path[j];
      row4col[j] = r;
      const int prev = col4row[r];
      col4row[r] = j;
      if (r == cur_row) break;
      j = prev;
    }
  }
}

}  // namespace pianola::env
