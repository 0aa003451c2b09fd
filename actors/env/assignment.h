// Exact minimum-cost assignment for rectangular cost matrices (the OT fingering reward's solver).
//
// Same problem as scipy.optimize.linear_sum_assignment: given an R x C matrix, pick min(R, C) cells,
// at most one per row and per column, minimising the sum. Solved by shortest augmenting paths with
// potentials (Jonker-Volgenant style), O(min^2 * max). The solver keeps its work buffers between
// calls so the per-step reward allocates nothing once warm. Not thread-safe: one per env.
#pragma once

#include <span>
#include <vector>

namespace pianola::env {

class AssignmentSolver {
 public:
  // cost is row-major rows x cols, finite. Returns, for each row, the assigned column or -1
  // (when rows > cols some rows stay unassigned). The returned span is valid until the next call.
  std::span<const int> solve(std::span<const double> cost, int rows, int cols);

  // Sum of the assigned costs of the last solve.
  double total_cost() const { return total_; }

 private:
  std::vector<double> u_, v_, shortest_;
  std::vector<int> path_, col4row_, row4col_, remaining_;
  std::vector<char> sr_, sc_;
  std::vector<double> transposed_;
  std::vector<int> result_;
  double total_ = 0;
};

}  // namespace pianola::env
