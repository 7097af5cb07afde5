#pragma once
// Matrices shared by every stored controller of one database (architecture notes,
// "The query"). For the condensed QP min 1/2 U'HU + h'U s.t. Gamma U <= gamma:
//
//   U_unc(theta) = -H^-1 h = Kr r + Kc c + Ku uref        unconstrained optimum
//   s(theta)     = Gamma U_unc - gamma                      its constraint slack
//   G            = Gamma H^-1 Gamma'                        (m x m)
//   W            = H^-1 Gamma'                              (n x m)
//
// For an active set a, stationarity H U + h + Gamma_a' lambda_a = 0 and
// Gamma_a U = gamma_a (eq. 2.31-2.32) give
//   lambda_a = M_a s_a,  M_a = (Gamma_a H^-1 Gamma_a')^-1 = (G_aa)^-1
//   U        = U_unc - W_a lambda_a
// so only a and M_a are per controller; everything above is per database.
#include <vector>

#include "epc/mpc/condensed.hpp"
#include "epc/types.hpp"

namespace epc {

class ParametricQp {
 public:
  /// Precomputes the shared matrices from a condensed problem (kept by value). Allocates.
  explicit ParametricQp(CondensedMpc mpc);

  const CondensedMpc& mpc() const { return mpc_; }
  int n() const { return mpc_.n(); }
  int m() const { return mpc_.m(); }
  int nu() const { return mpc_.nu(); }

  const Mat& Hinv() const { return Hinv_; }  ///< n x n
  const Mat& W() const { return W_; }        ///< n x m, H^-1 Gamma'
  const Mat& G() const { return G_; }        ///< m x m, Gamma H^-1 Gamma'
  const Mat& Kr() const { return Kr_; }      ///< n x N nx
  const Mat& Kc() const { return Kc_; }      ///< n x nx
  const Mat& Ku() const { return Ku_; }      ///< n x n

  /// U_unc (n) and gamma (m), then s = Gamma U_unc - gamma (m). Does not allocate.
  void unconstrained(const MpcParameters& p, VecRef U_unc, VecRef gamma, VecRef s) const;

 private:
  CondensedMpc mpc_;
  Mat Hinv_, W_, G_, Kr_, Kc_, Ku_;
};

/// Tolerances of the parametric KKT check. A row i outside the active set is
/// accepted while its predicted constraint value exceeds the bound by at most
/// `primal`; an active multiplier is accepted down to -`dual`. On a region boundary
/// (a weakly active row: zero multiplier, or zero slack) both neighbouring active
/// sets pass; the QP solution is continuous in theta, so either gives the optimum
/// up to O(tolerance) — which one is taken is decided by the query order.
struct KktTolerances {
  double primal = 1e-9;
  double dual = 1e-9;
};

/// Per-thread scratch for checks and command evaluation, sized from a ParametricQp.
/// Allocates at construction only.
struct LawWorkspace {
  explicit LawWorkspace(const ParametricQp& qp);
  Vec U_unc;                      ///< n
  Vec gamma;                      ///< m
  Vec s;                          ///< m
  Vec v;                          ///< m, scratch: s - G_a lambda
  Vec lambda;                     ///< up to n active multipliers
  Vec s_a;                        ///< up to n gathered slacks
  Vec U;                          ///< n, plan of the last accepted check
  Vec tmp_n;                      ///< n scratch
  Vec cbar;                       ///< N nx scratch (E form)
  std::vector<char> active_mask;  ///< m, zero between calls
};

}  // namespace epc
