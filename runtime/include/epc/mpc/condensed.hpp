#pragma once
// The condensed MPC quadratic program of report eq. 2.28-2.30:
//
//   min_U 1/2 U'HU + h'U   s.t.  Gamma U <= gamma
//   H     = Bbar' Qbar Bbar + Rbar                      (n x n, n = N nu)
//   h     = Bbar' Qbar (cbar - r) - Rbar uref            (n)
//   Gamma = [Gxbar Bbar; Gubar]                          (m x n, m = mx + mu)
//   gamma = [gx - Gxbar cbar; gu]                        (m)
//   cbar  = Cbar c,  Cbar = [I; A + I; ...; sum_{i<N} A^i]   (eq. 2.28)
//
// H and Gamma depend only on (A, B, Q, R, Gx, Gu) and are fixed; every run-time
// quantity — the reference r (N nx, deviation coordinates r_k - x0), the affine
// term c (nx), the input reference uref (N nu) and the bounds gx (mx), gu (mu) —
// enters only h and gamma, through the fixed affine maps kept here.
#include <vector>

#include "epc/mpc/problem.hpp"
#include "epc/types.hpp"

namespace epc {

/// The run-time parameters theta of one QP instance.
struct MpcParameters {
  Vec r;     ///< N nx: references r_1..r_N, relative to the current state
  Vec c;     ///< nx: affine term c~ of eq. 2.25 (model offset, learned disturbance)
  Vec uref;  ///< N nu: input references uref_0..uref_{N-1}
  Vec gx;    ///< mx: stacked state-constraint bounds (possibly tightened)
  Vec gu;    ///< mu: stacked input-constraint bounds

  /// Zero reference, c and uref; nominal bounds of `problem`. Allocates.
  static MpcParameters nominal(const MpcProblem& problem);
};

class CondensedMpc {
 public:
  /// Condenses `problem` (which must validate). Allocates; offline or at load.
  explicit CondensedMpc(const MpcProblem& problem);

  int nx() const { return nx_; }
  int nu() const { return nu_; }
  int N() const { return N_; }
  int n() const { return static_cast<int>(H_.rows()); }      ///< decision variables N nu
  int m() const { return static_cast<int>(Gamma_.rows()); }  ///< constraint rows mx + mu
  int mx() const { return mx_; }
  int mu() const { return mu_; }

  const Mat& H() const { return H_; }          ///< n x n, symmetric positive definite
  const Mat& Gamma() const { return Gamma_; }  ///< m x n
  const Mat& Bbar() const { return Bbar_; }    ///< N nx x n
  const Mat& Cbar() const { return Cbar_; }    ///< N nx x nx
  const Mat& Qbar() const { return Qbar_; }    ///< N nx x N nx (block diagonal)
  const Mat& Rbar() const { return Rbar_; }    ///< n x n (block diagonal)
  const Mat& Gxbar() const { return Gxbar_; }  ///< mx x N nx (block diagonal)
  const Mat& Gubar() const { return Gubar_; }  ///< mu x n (block diagonal)
  const std::vector<ConstraintRow>& rows() const { return rows_; }  ///< m entries, Gamma's order

  /// h = Hr r + Hc c + Hu uref with Hr = -Bbar'Qbar, Hc = Bbar'Qbar Cbar, Hu = -Rbar.
  const Mat& h_r() const { return h_r_; }  ///< n x N nx
  const Mat& h_c() const { return h_c_; }  ///< n x nx
  const Mat& h_u() const { return h_u_; }  ///< n x n
  /// gamma = [gx; gu] + gamma_c c, gamma_c = [-Gxbar Cbar; 0].
  const Mat& gamma_c() const { return gamma_c_; }  ///< m x nx

  /// Writes h (n) for the parameters. Does not allocate.
  void linear_term(const MpcParameters& p, VecRef h) const;
  /// Writes gamma (m) for the parameters. Does not allocate.
  void bounds(const MpcParameters& p, VecRef gamma) const;
  /// Predicted states x_1..x_N (N nx) for inputs U: x = Bbar U + Cbar c. Does not allocate.
  void predict(ConstVecRef U, ConstVecRef c, VecRef x) const;
  /// Constant dropped when condensing: 1/2 (cbar - r)'Qbar(cbar - r) + 1/2 uref'Rbar uref.
  /// With it, 1/2 U'HU + h'U + constant equals the cost of eq. 2.27. Allocates.
  double cost_constant(const MpcParameters& p) const;
  /// nullptr if p has the sizes this problem expects and finite entries; else a static
  /// message naming the field and the expected form. Does not allocate.
  const char* check_parameters(const MpcParameters& p) const;

 private:
  int nx_, nu_, N_, mx_, mu_;
  Mat H_, Gamma_, Bbar_, Cbar_, Qbar_, Rbar_, Gxbar_, Gubar_;
  Mat h_r_, h_c_, h_u_, gamma_c_;
  std::vector<ConstraintRow> rows_;
};

}  // namespace epc
