#pragma once
// The linear MPC problem of report eq. 2.25-2.27, before condensing.
//
//   min  sum_{k=0}^{N-1} 1/2 (x_{k+1} - r_{k+1})' Q_{k+1} (x_{k+1} - r_{k+1})
//                       + 1/2 (u_k - uref_k)' R_k (u_k - uref_k)
//   s.t. x_{k+1} = A x_k + B u_k + c,   x_0 = 0 (deviation coordinates about the current state)
//        Gx_{k+1} x_{k+1} <= gx_{k+1},  Gu_k u_k <= gu_k
//
// A, B, the weights and the constraint matrices are fixed by the problem; the
// reference r, the affine term c, uref and the bounds gx, gu are run-time
// parameters. Constraint matrices may differ per step (any rows on any step).
#include <string>
#include <vector>

#include "epc/types.hpp"

namespace epc {

enum class ConstraintSide : int { kState = 0, kInput = 1 };

/// Metadata of one row of the stacked constraint matrix Gamma (eq. 2.30).
struct ConstraintRow {
  ConstraintSide side = ConstraintSide::kState;
  /// Step of the constrained quantity: x_{step} with step in 1..N for state rows,
  /// u_{step} with step in 0..N-1 for input rows.
  int step = 0;
  /// Variable index when the row is a box row (+e_i or -e_i), else -1.
  int box_index = -1;
  /// +1 for an upper box row (e_i' z <= b), -1 for a lower one (-e_i' z <= -b), 0 otherwise.
  int box_sign = 0;
};

struct MpcProblem {
  int nx = 0;
  int nu = 0;
  int N = 0;            ///< horizon (number of predicted steps)
  double dt = 0.0;      ///< prediction step [s]
  Mat A;                ///< nx x nx
  Mat B;                ///< nx x nu
  std::vector<Mat> Q;   ///< N entries; Q[k] (nx x nx) weights x_{k+1}
  std::vector<Mat> R;   ///< N entries; R[k] (nu x nu) weights u_k
  std::vector<Mat> Gx;  ///< N entries; Gx[k] (rows_k x nx) constrains x_{k+1}; may have 0 rows
  std::vector<Mat> Gu;  ///< N entries; Gu[k] (rows_k x nu) constrains u_k; may have 0 rows
  std::vector<Vec> gx;  ///< N entries; nominal right-hand sides of Gx[k] (run-time parameters)
  std::vector<Vec> gu;  ///< N entries; nominal right-hand sides of Gu[k]
  /// Per-step box metadata (same shape as Gx/Gu rows), filled by the add_* helpers.
  std::vector<std::vector<ConstraintRow>> state_rows;
  std::vector<std::vector<ConstraintRow>> input_rows;

  /// An empty problem of the given size: zero weights, no constraints. Allocates.
  static MpcProblem create(const Mat& A, const Mat& B, int N, double dt);

  /// Same weights on every step. Q: nx x nx, R: nu x nu.
  void set_weights(const Mat& Qk, const Mat& Rk);
  /// lower <= x_{k}[index] <= upper on every predicted state k = 1..N (two rows each).
  /// An infinite side adds no row.
  void add_state_box(int index, double lower, double upper);
  /// lower <= u_k[index] <= upper on every input k = 0..N-1.
  void add_input_box(int index, double lower, double upper);
  /// a' x_{step} <= b on one predicted state (step in 1..N). a: nx.
  void add_state_row(int step, const Vec& a, double b);
  /// a' u_{step} <= b on one input (step in 0..N-1). a: nu.
  void add_input_row(int step, const Vec& a, double b);

  int state_constraint_count() const;
  int input_constraint_count() const;
  /// Stacked nominal bounds gx (state_constraint_count) and gu (input_constraint_count).
  Vec stacked_gx() const;
  Vec stacked_gu() const;

  /// State bounds in deviation coordinates about x_nom (nx): the rows constrain absolute
  /// states, Gx x_k <= gx, and the MPC predicts xbar_k = x_k - x_nom, so the bound on xbar is
  /// gx - Gx x_nom. Writes the stacked result (state_constraint_count) into gx_out.
  /// Does not allocate.
  void deviation_state_bounds(ConstVecRef x_nom, VecRef gx_out) const;

  /// Empty string if consistent; otherwise a message naming the first bad field and
  /// what was expected: dt in [kMinPredictionStep, kMaxPredictionStep] (epc/mpc/limits.hpp),
  /// A finite and invertible, B finite and nonzero, sizes, symmetry, positive
  /// (semi)definiteness, finiteness, row metadata equal to the rows (side, step, and a box row
  /// exactly box_sign * e_box_index), and per step nominal bounds that some state and some
  /// input satisfy (a small QP per step). Allocates.
  std::string validate() const;
};

}  // namespace epc
