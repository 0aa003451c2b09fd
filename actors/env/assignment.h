// Exact minimum-cost assignment for rectangular cost matrices (the OT fingering reward's solver).
//
// Same problem as scipy.optimize.linear_sum_assignment: given an R x C matrix, pick min(R, C) cells,
// at most one per row and per column, minimising the sum. Solved by shortest augmenting paths with
// dual potentials (Jonker-Volgenant as described by Crouse 2016, the method scipy uses), with the
// matrix transposed internally when R > C so the outer loop runs over the smaller side:
// O(min^2 * max) time. Ties between optimal assignments are broken arbitrarily (any optimum).
//
// The solver keeps its work buffers between calls: once it has solved a problem at least as large
// in each dimension, solve() allocates nothing. About a microsecond for 10 x 5 on a desktop core.
// Not thread-safe: one solver per env.
#pragma once

#include <span>
#include <vector>

namespace pianola::env {

class AssignmentSolver {
 public:
  // cost is row-major rows x cols (cost.size() == rows * cols), every entry finite; a non-finite
  // entry or a size mismatch is a caller bug and fails a PIANOLA_CHECK. Returns, for each row, the
  // assigned column or -1 (when rows > cols, rows - cols rows stay unassigned). rows == 0 or
  // cols == 0 gives all -1 and a total of 0. The returned span is valid until the next call.
  std::span<const int> solve(std::span<const double> cost, int rows, int cols);

  // Sum of the assigned costs of the last solve (0 before the first).
  double total_cost() const { return total_; }

 private:
  // Solves the nr x nc problem in `c` (row-major, nr <= nc), filling col4row_.
  void solve_wide(const double* c, int nr, int nc);

  // Dual potentials of the (possibly transposed) problem's rows and columns.
  std::vector<double> u_, v_;
  // Per augmentation: shortest reduced path cost to each column, and the row it was reached from.
  std::vector<double> shortest_;
  std::vector<int> path_;
  // The current matching of the (possibly transposed) problem, -1 where unmatched.
  std::vector<int> col4row_, row4col_;
  // Columns not yet scanned in the current augmentation (first num_remaining entries).
  std::vector<int> remaining_;
  // Rows and columns visited in the current augmentation.
  std::vector<char> sr_, sc_;
  // cost transposed to cols x rows when rows > cols.
  std::vector<double> transposed_;
  // Per original row: assigned column or -1 (what solve() returns).
  std::vector<int> result_;
  double total_ = 0;
};

}  // namespace pianola::env
