#pragma once
// The affine controller of one optimal active set (report eq. 2.31-2.35), in three
// evaluations that give the same answer.
//
// Compact form (architecture notes): stores the active rows a and
// M_a = (Gamma_a H^-1 Gamma_a')^-1; with the per-query U_unc and s of ParametricQp,
//   lambda_a = M_a s_a,   U = U_unc - (H^-1 Gamma')_a lambda_a.
//
// E form (the report's cached matrices): E1 = Gamma_a H^-1, E2 = -(E1 Gamma_a')^-1,
// E3 = E1' E2, E4 = H^-1 + E3 E1. With h = Htheta theta_b (eq. 2.30),
//   U        = -E4 h - E3 gamma_a                                   (eq. 2.33)
//   lambda_a =  E3' h + E2 gamma_a                                  (eq. 2.35)
// which, with h = Bbar'Qbar(cbar - r) - Rbar uref and E5 = E4 Bbar'Qbar,
// E6 = E3'Bbar'Qbar, reads U = E5 r - E5 cbar + E4 Rbar uref - E3 gamma_a and
// lambda_a = -E6 r + E6 cbar - E3'Rbar uref + E2 gamma_a. The report prints eq. 2.35
// with the c, uref and bound terms of the opposite sign; the form here is derived from
// eq. 2.32 and checked against the QP solver. The products -E4 Htheta and E3' Htheta
// are cached so that a check needs no product with h.
//
// Uncached form (the report's baseline): the E matrices are formed in the workspace at
// every check from (H^-1, Gamma, a).
//
// A controller applies at theta when the KKT conditions hold there: dual feasibility
// lambda_a >= -tol and primal feasibility of the inactive rows Gamma_i U - gamma_i <= tol.
#include <vector>

#include "epc/control/parametric_qp.hpp"
#include "epc/types.hpp"

namespace epc {

/// Outcome of checking one controller at one parameter.
struct LawCheck {
  bool applies = false;
  /// Largest violation seen before the check stopped: inactive rows' Gamma_i U - gamma_i and
  /// active rows' -lambda_i. Non-positive when theta is strictly inside the region.
  double worst = 0.0;
};

/// True if `active` is a valid row set for `qp`: in range, distinct, at most n rows.
bool valid_active_set(const ParametricQp& qp, IndexSpan active);

class CompactLaw {
 public:
  CompactLaw() = default;
  /// Builds the law of `active` (distinct, linearly independent rows of the block, any order).
  /// Returns false if the set is malformed or Gamma_a H^-1 Gamma_a' is numerically singular.
  /// Allocates.
  bool build(const ParametricQp& qp, const std::vector<int>& active);

  const std::vector<int>& active() const { return active_; }
  const Mat& M() const { return M_; }  ///< na x na

  /// Checks the KKT conditions at the parameter prepared in `ws` (ParametricQp::prepare).
  /// Leaves lambda_a in ws.lambda and, when the dual check passes, the plan in ws.U.
  /// Does not allocate.
  LawCheck check(const ParametricQp& qp, const KktTolerances& tol, LawWorkspace& ws) const;
  /// After check(): the block's first-step inputs (nu_first) into u0. Does not allocate.
  void first_input(const ParametricQp& qp, const LawWorkspace& ws, VecRef u0) const;
  /// After check(): the whole plan U (n) into ws.U. Does not allocate.
  void plan(const ParametricQp& qp, LawWorkspace& ws) const;

 private:
  std::vector<int> active_;
  Mat M_;
};

/// The compact check with the active rows and M given explicitly (views into a database's
/// flat arrays). Same semantics as CompactLaw::check: dual feasibility of lambda_a = M_a s_a
/// first, then the plan U = U_unc - W_a lambda_a into ws.U and the inactive rows'
/// Gamma_i U - gamma_i <= tol with early exit (ParametricQp::primal_feasible). Reads ws.s
/// and the bounds of gather() + unconstrained(). Does not allocate.
LawCheck compact_check(const ParametricQp& qp, IndexSpan active, const Eigen::Ref<const Mat>& M,
                       const KktTolerances& tol, LawWorkspace& ws);
/// The same check on the lazy path: after ParametricQp::unconstrained_optimum() only, the
/// active slacks computed on demand (one sparse row product each). M: na x na,
/// column-major (a database's flat array). Bitwise the same verdict, worst, lambda_a and
/// plan as compact_check after gather() + unconstrained(). Does not allocate.
LawCheck compact_check_lazy(const ParametricQp& qp, IndexSpan active, const double* M,
                            const KktTolerances& tol, LawWorkspace& ws);
/// u0 (nu_first) after compact_check on the same rows. Does not allocate.
void compact_first_input(const ParametricQp& qp, IndexSpan active, const LawWorkspace& ws,
                         VecRef u0);
/// Plan U (n) into ws.U after compact_check on the same rows. Does not allocate.
void compact_plan(const ParametricQp& qp, IndexSpan active, LawWorkspace& ws);

class EFormLaw {
 public:
  EFormLaw() = default;
  /// Forms E1..E4 and the cached products for `active`. Same preconditions as
  /// CompactLaw::build. Allocates.
  bool build(const ParametricQp& qp, const std::vector<int>& active);

  const std::vector<int>& active() const { return active_; }
  const Mat& E1() const { return E1_; }  ///< na x n
  const Mat& E2() const { return E2_; }  ///< na x na
  const Mat& E3() const { return E3_; }  ///< n x na
  const Mat& E4() const { return E4_; }  ///< n x n

  /// Evaluates lambda_a (eq. 2.35) and U (eq. 2.33) from the gathered parameters in ws
  /// (ParametricQp::gather) and checks the KKT conditions; U goes to ws.U. Does not allocate.
  LawCheck check(const ParametricQp& qp, const KktTolerances& tol, LawWorkspace& ws) const;

 private:
  std::vector<int> active_;
  Mat E1_, E2_, E3_, E4_, E4h_, E3h_;
};

/// The report's non-cached baseline: forms E1, E2 (and the plan) in ws.scratch for `active`
/// at every call, then checks as EFormLaw. Returns applies = false for a singular set.
/// Does not allocate.
LawCheck uncached_check(const ParametricQp& qp, IndexSpan active, const KktTolerances& tol,
                        LawWorkspace& ws);

}  // namespace epc
