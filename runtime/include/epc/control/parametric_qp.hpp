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
  Vec v;        ///< m, Gamma U - gamma of the last check on its inactive rows
  Vec lambda;   ///< up to n active multipliers
  Vec s_a;      ///< up to n gathered slacks or bounds
  Vec U;        ///< n, plan of the last evaluated law
  Mat scratch;  ///< n x (n + m + 2), matrices formed per check by the uncached form
  std::vector<char> active_mask;  ///< m, zero between calls
};

}  // namespace epc
