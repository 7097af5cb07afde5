#pragma once
// The affine controller of one optimal active set (report eq. 2.31-2.35), in two
// equivalent forms.
//
// Compact form (architecture notes): stores the active rows a and
// M_a = (Gamma_a H^-1 Gamma_a')^-1; with the per-query U_unc and s of ParametricQp,
//   lambda_a = M_a s_a,   U = U_unc - (H^-1 Gamma')_a lambda_a.
//
// E form (the report's cached matrices, eq. 2.33/2.35 with the signs re-derived
// from eq. 2.32): with E1 = Gamma_a H^-1, E2 = -(E1 Gamma_a')^-1, E3 = E1' E2,
// E4 = H^-1 + E3 E1, E5 = E4 Bbar'Qbar, E6 = E3' Bbar'Qbar, cbar = Cbar c and
// gamma_a the active rows of gamma = [gx - Gxbar cbar; gu]:
//   U        =  E5 r - E5 cbar + E4 Rbar uref - E3 gamma_a          (eq. 2.33)
//   lambda_a = -E6 r + E6 cbar - E3' Rbar uref + E2 gamma_a         (eq. 2.35, corrected:
//              the report prints the c, uref and bound terms with the opposite sign)
//
// A controller applies at theta when the KKT conditions hold there: dual
// feasibility lambda_a >= -tol and primal feasibility of the inactive rows
// Gamma_i U - gamma_i <= tol. Both forms give the same answer; the compact one
// costs O(na^2) bytes per controller and O(na m) flops per check.
#include <vector>

#include "epc/control/parametric_qp.hpp"
#include "epc/types.hpp"

namespace epc {

/// Outcome of checking one controller at one parameter.
struct LawCheck {
  bool applies = false;
  /// Largest violation found: max over inactive rows of (Gamma_i U - gamma_i) and over
  /// active rows of (-lambda_i). Non-positive when the point is strictly inside the region.
  double worst = 0.0;
};

class CompactLaw {
 public:
  CompactLaw() = default;
  /// Builds the law of `active` (sorted, distinct, linearly independent rows of Gamma).
  /// Returns false if the set is out of range or Gamma_a H^-1 Gamma_a' is singular
  /// (rows not linearly independent). Allocates.
  bool build(const ParametricQp& qp, const std::vector<int>& active);

  const std::vector<int>& active() const { return active_; }
  const Mat& M() const { return M_; }  ///< na x na

  /// Checks the KKT conditions at the parameter whose U_unc, gamma and s are already in
  /// `ws` (ParametricQp::unconstrained). Leaves lambda_a in ws.lambda. Does not allocate.
  LawCheck check(const ParametricQp& qp, const KktTolerances& tol, LawWorkspace& ws) const;
  /// After check(): the first input u_0 (nu) and, optionally, the whole plan U (n) into ws.U.
  /// Does not allocate.
  void first_input(const ParametricQp& qp, const LawWorkspace& ws, VecRef u0) const;
  void plan(const ParametricQp& qp, LawWorkspace& ws) const;

 private:
  std::vector<int> active_;
  Mat M_;
};

class EFormLaw {
 public:
  EFormLaw() = default;
  /// Forms E1..E6 (and the cached products E4 Rbar, E3' Rbar) for `active`. Same
  /// preconditions as CompactLaw::build. Allocates.
  bool build(const ParametricQp& qp, const std::vector<int>& active);

  const std::vector<int>& active() const { return active_; }
  const Mat& E1() const { return E1_; }  ///< na x n
  const Mat& E2() const { return E2_; }  ///< na x na
  const Mat& E3() const { return E3_; }  ///< n x na
  const Mat& E4() const { return E4_; }  ///< n x n
  const Mat& E5() const { return E5_; }  ///< n x N nx
  const Mat& E6() const { return E6_; }  ///< na x N nx

  /// Evaluates lambda_a (eq. 2.35) and U (eq. 2.33) from the parameters alone and checks
  /// the KKT conditions. Writes ws.cbar, ws.gamma, ws.lambda, ws.U. Does not allocate.
  LawCheck check(const ParametricQp& qp, const MpcParameters& p, const KktTolerances& tol,
                 LawWorkspace& ws) const;

 private:
  std::vector<int> active_;
  Mat E1_, E2_, E3_, E4_, E5_, E6_, E4R_, E3tR_;
};

}  // namespace epc
