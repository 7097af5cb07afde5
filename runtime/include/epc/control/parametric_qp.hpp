#pragma once
// The parametric QP of one block of the condensed MPC (or of the whole problem), with
// the matrices shared by every stored controller of that block (architecture notes,
// "The query"):
//
//   theta  = [r (N nx); c (nx); uref (N nu)]     run-time parameters, stacked
//   g      = [gx; gu]                            run-time bounds, stacked
//   h      = Htheta theta_b                      (n)   eq. 2.30, restricted to the block
//   gamma  = g_rows + Gtheta theta_b             (m)
//   U_unc  = -H^-1 h = K theta_b                 unconstrained optimum
//   s      = Gamma U_unc - gamma                 its constraint slack
//   G      = Gamma H^-1 Gamma',  W = H^-1 Gamma'
//
// theta_b is theta restricted to the entries the block depends on (the x axis of the
// outer loop never reads the y reference), which keeps per-query work proportional
// to the block. For an active set a, stationarity and complementarity (eq. 2.31-2.32)
// give lambda_a = M_a s_a with M_a = G_aa^-1 and U = U_unc - W_a lambda_a.
//
// Two ways to prepare a query:
//   eager  gather() + unconstrained(): theta_b, gamma, U_unc and every slack s up front;
//   lazy   unconstrained_optimum(): U_unc = K theta (the gather fused into the product)
//          and the bounds gamma, no slack. slack(i) then costs one sparse row product for
//          the rows a candidate reads (its active rows), and primal_feasible() judges the
//          plan U row by row on Gamma_i U - gamma_i, stopping after the first violation.
// Both give bitwise the same s_i, gamma_i and U_unc (same operations in the same order).
//
// Structure used by primal_feasible() (found at construction, exact comparisons only, so
// any polytopic Gamma goes through the same code, merely without the shortcut):
//   mirror rows: Gamma_q = -Gamma_p and Gtheta_q = -Gtheta_p (the two sides of a box). Then
//     Gamma_q U = -(Gamma_p U) exactly (negation is exact), so one product serves both rows:
//       v_q = -(Gamma_p U) - gamma_q = -v_p - gamma_p - gamma_q
//     (for U = U_unc: s_q = -s_p - gamma_p - gamma_q);
//   chained rows: Gamma_i = Gamma_p + d where d is non-zero only on columns where Gamma_p
//     is zero (a velocity row is the previous step's row plus one input): Gamma_i U =
//     Gamma_p U + d U, O(nnz d) instead of O(nnz Gamma_i). Nothing cancels, so the value
//     differs from the direct sum by rounding in the summation order only.
#include <vector>

#include "epc/mpc/condensed.hpp"
#include "epc/types.hpp"

namespace epc {

struct LawWorkspace;

/// Layout of the stacked parameters of a condensed problem.
struct ParameterLayout {
  int nx = 0, nu = 0, N = 0, mx = 0, mu = 0;
  int theta_size() const { return N * nx + nx + N * nu; }
  int bound_size() const { return mx + mu; }
  /// Writes theta (theta_size) and g (bound_size). Does not allocate.
  void stack(const MpcParameters& p, VecRef theta, VecRef g) const;
  /// The inverse of stack(): r, c, uref from theta and gx, gu from g. Allocates only where a
  /// member of `p` is not already of its size.
  void unstack(ConstVecRef theta, ConstVecRef g, MpcParameters& p) const;
};

class ParametricQp {
 public:
  /// The whole condensed problem. Allocates.
  explicit ParametricQp(const CondensedMpc& mpc);
  /// One block: decision variables `vars` and constraint rows `rows` (both ascending, global
  /// indices into U and Gamma). The block must be decoupled from the rest (H and Gamma have no
  /// entries linking `vars` to other variables on these rows). Allocates.
  ParametricQp(const CondensedMpc& mpc, const std::vector<int>& vars, const std::vector<int>& rows);

  int n() const { return static_cast<int>(H_.rows()); }
  int m() const { return static_cast<int>(Gamma_.rows()); }
  /// Leading entries of vars() that are first-step inputs (u_0), in input order.
  int nu_first() const { return nu_first_; }
  const ParameterLayout& layout() const { return layout_; }
  const std::vector<int>& vars() const { return vars_; }
  const std::vector<int>& rows() const { return rows_; }
  const std::vector<int>& theta_columns() const { return cols_; }

  const Mat& H() const { return H_; }            ///< n x n
  const Mat& Gamma() const { return Gamma_; }    ///< m x n
  const Mat& Hinv() const { return Hinv_; }      ///< n x n
  const Mat& W() const { return W_; }            ///< n x m
  const Mat& G() const { return G_; }            ///< m x m
  const Mat& Htheta() const { return Htheta_; }  ///< n x |cols|
  const Mat& K() const { return K_; }            ///< n x |cols|
  const Mat& Gtheta() const { return Gtheta_; }  ///< m x |cols|

  /// Gathers theta_b from theta (theta_size) and gamma from g (bound_size) into ws.
  /// Does not allocate.
  void gather(ConstVecRef theta, ConstVecRef g, LawWorkspace& ws) const;
  /// After gather(): U_unc and s into ws. Does not allocate.
  void unconstrained(LawWorkspace& ws) const;
  /// Stacks p into ws.theta / ws.g, then gather() and unconstrained(). Does not allocate.
  void prepare(const MpcParameters& p, LawWorkspace& ws) const;
  /// h (n) for the gathered parameters in ws. Does not allocate.
  void linear_term(const LawWorkspace& ws, VecRef h) const;

  // ---- lazy path (the runtime query): theta (theta_size) and g (bound_size) stacked ----
  // (plain vectors, not Ref: no temporary per call on the hot path)
  /// U_unc = K theta_b into ws.U_unc, reading theta_b straight from theta, and the bounds
  /// gamma (in the order primal_feasible() reads them); no slack. U_unc and the bounds
  /// are bitwise those of gather() + unconstrained(). Does not allocate.
  void unconstrained_optimum(const Vec& theta, const Vec& g, LawWorkspace& ws) const;
  /// gamma_i (row i of the block) from the stacked theta and g; bitwise equal to
  /// gather()'s ws.gamma(i). Does not allocate.
  double bound(int i, const Vec& theta, const Vec& g) const;
  /// s_i = Gamma_i U_unc - gamma_i after unconstrained_optimum() or gather(); bitwise
  /// equal to unconstrained()'s ws.s(i). Does not allocate.
  double slack(int i, const LawWorkspace& ws) const;
  /// Primal feasibility of the plan in ws.U on every row outside `active`:
  /// v_i = Gamma_i U - gamma_i <= tol (NaN fails), evaluated in chunks of rows with an
  /// exit after the first chunk holding a violation. Raises `worst` to the largest v_i
  /// evaluated. Needs the bounds of unconstrained_optimum() or gather(). Does not allocate.
  bool primal_feasible(IndexSpan active, double tol, LawWorkspace& ws, double& worst) const;
  /// The row q with Gamma_q = -Gamma_i and Gtheta_q = -Gtheta_i used by the mirror identity,
  /// or -1 (each row has at most one; the pairing is symmetric).
  int mirror_row(int i) const { return mirror_row_[static_cast<std::size_t>(i)]; }

 private:
  void finish(const CondensedMpc& mpc);

  ParameterLayout layout_;
  int nu_first_ = 0;
  std::vector<int> vars_, rows_, cols_;
  Mat H_, Gamma_, Hinv_, W_, G_, Htheta_, K_, Gtheta_;
  // The per-query products exploit structure: Gamma is mostly box rows (one entry) and
  // prefix sums (state rows of a chain of integrators), so it is kept in compressed rows;
  // gamma depends on only a few parameters (c), so Gtheta is kept on its non-zero columns.
  std::vector<int> gamma_row_ptr_, gamma_col_;
  std::vector<double> gamma_val_;
  std::vector<int> gtheta_cols_;  // columns of theta_b that Gtheta reads
  Mat Gtheta_nz_;                 // m x |gtheta_cols_|

  static constexpr int kPanel = 12;      // 6 SSE2 accumulators
  static constexpr int kSweepChunk = 8;  // entries of the primal sweep between verdicts
  void build_lazy_structure();
  void pack_k();
  double bound_at(int i, const double* theta, const double* g) const {
    double acc = g[rows_[static_cast<std::size_t>(i)]];
    for (int k = gt_row_ptr_[static_cast<std::size_t>(i)];
         k < gt_row_ptr_[static_cast<std::size_t>(i) + 1]; ++k)
      acc += theta[gt_theta_[static_cast<std::size_t>(k)]] * gt_val_[static_cast<std::size_t>(k)];
    return acc;
  }
  void fill_bounds(const double* theta, const double* g, LawWorkspace& ws) const;

  // Gtheta by rows on its non-zeros, indexed into the full theta, in the column order
  // gather() uses: gamma_i = g[rows_[i]] + sum_k gt_val_[k] theta[gt_theta_[k]].
  std::vector<int> gt_row_ptr_, gt_theta_;
  std::vector<double> gt_val_;
  // K in row panels of up to kPanel rows (zero padded to an even width), column j of panel
  // p at k_pack_[k_panel_ptr_[p] + j * width]: the accumulators of a panel stay in
  // registers over all columns, and every row still sums its columns in order j = 0, 1, ...
  std::vector<double> k_pack_;
  std::vector<int> k_panel_ptr_, k_panel_row_, k_panel_rows_, k_panel_width_;
  std::vector<int> mirror_row_;  // m
  // The primal sweep over the representative rows e = 0..ne-1 (a row without mirror, or the
  // first of a pair), ascending: y_e = (base >= 0 ? y_base : 0) + sum over [begin, end) of
  // val * U[col]; row `row` is judged on y_e - b[e], its mirror on -y_e - b[ne + e].
  // b (LawWorkspace::bounds) holds gamma in these slots, +inf where there is no mirror
  // (or, during a check, on the active rows): such a slot always passes.
  struct SweepRow {
    int row, base, begin, end;
  };
  std::vector<SweepRow> sweep_;
  std::vector<int> slot_of_row_;  // m: the slot of b holding gamma_i
  std::vector<int> slot_g_;       // 2 ne: the entry of g in each slot, -1 for +inf
  bool bounds_dense_ = false;     // every slot has an entry of g (no +inf slot)
  // Gtheta terms of a mirror pair, in the representative row's order: p = theta[theta] * val,
  // b[slot] += p, b[ne + slot] -= p (the mirror's terms are the exact negations).
  std::vector<int> pair_slot_, pair_theta_;
  std::vector<double> pair_val_;
  // Gtheta terms of the other rows by slot, in each row's order: b[slot] += theta[theta] * val.
  std::vector<int> term_slot_, term_theta_;
  std::vector<double> term_val_;
  std::vector<int> sweep_col_;
  std::vector<double> sweep_val_;
  // When every sweep entry has exactly one term (box and chained rows): y_e = y[base + 1] +
  // val0 * U[col0] with y[0] = 0, from these flat arrays.
  bool sweep_single_ = false;
  std::vector<int> sweep_base1_, sweep_col0_;
  std::vector<double> sweep_val0_;
  // The single-term sweep in segments of consecutive entries of one kind, none across a chunk
  // boundary: kFree (no base: 0 + t), kChain (the base is the entry before: its sum stays in a
  // register instead of a store and a reload), kGeneral (any other base, read from y).
  enum SegmentKind : int { kFree = 0, kChain = 1, kGeneral = 2 };
  struct SweepSegment {
    int begin, end, kind;
    bool chunk_end;  // the last segment of its chunk: the verdict is looked at after it
  };
  std::vector<SweepSegment> sweep_segments_;
};

/// Tolerances of the parametric KKT check. A row outside the active set is accepted
/// while its predicted value exceeds the bound by at most `primal`; an active
/// multiplier is accepted down to -`dual`. On a region boundary (a weakly active row:
/// zero multiplier, or zero slack) both neighbouring active sets pass; the QP solution
/// is continuous in theta, so either gives the optimum up to O(tolerance), and the query
/// order decides which one is used.
struct KktTolerances {
  double primal = 1e-9;
  double dual = 1e-9;
};

/// Per-thread scratch for checks and command evaluation, sized from a ParametricQp.
/// Allocates at construction only.
struct LawWorkspace {
  explicit LawWorkspace(const ParametricQp& qp);
  Vec theta;    ///< theta_size, stacked parameters
  Vec g;        ///< bound_size, stacked bounds
  Vec theta_b;  ///< |cols|
  Vec U_unc;    ///< n
  Vec gamma;    ///< m
  Vec s;        ///< m
  Vec v;        ///< m, Gamma U - gamma of the last E-form or uncached check
  Vec y;  ///< m + 1: 0, then the row products Gamma_i U of the last primal sweep (by sweep entry)
  Vec bounds;   ///< 2m, gamma by sweep slot (ParametricQp::unconstrained_optimum, gather)
  Vec held;     ///< n, bounds of the active rows while primal_feasible() masks them
  Vec lambda;   ///< up to n active multipliers
  Vec s_a;      ///< up to n gathered slacks or bounds
  Vec U;        ///< n, plan of the last evaluated law
  Mat scratch;  ///< n x (n + m + 2), matrices formed per check by the uncached form
  std::vector<char> active_mask;  ///< m, zero between calls
};

}  // namespace epc
