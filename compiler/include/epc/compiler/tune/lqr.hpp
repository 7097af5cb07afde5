#pragma once
// Finite-horizon discrete LQR by the Riccati recursion (report eq. 2.43-2.44), written for the
// cost of this project's MPC so that the unconstrained MPC's first input is u_0 = K_0 x_0.
//
// The project's MPC (mpc/problem.hpp, eq. 2.27) without constraints, reference or offset is
//
//   min_{u_0..u_{N-1}}  sum_{k=0}^{N-1} 1/2 (x_{k+1}' Q_{k+1} x_{k+1} + u_k' R_k u_k)
//   s.t.                x_{k+1} = A x_k + B u_k,   x_0 given,
//
// where Q_{k+1} is MpcProblem::Q[k] (so Q_N = Q[N-1] is the terminal weight) and R_k is
// MpcProblem::R[k]. The report's LQR (eq. 2.38) weights x_0..x_{N-1} with Q, x_N with Qf and
// has no factor 1/2. The two differ by the constant x_0' Q x_0 (x_0 is given) and by the
// factor 2, neither of which moves the minimiser: with Q_k = Q (k = 1..N-1) and Q_N = Qf both
// have the same gains K_t, and P_t equal to the report's for t = 1..N. Only P_0 differs: here
// it carries no weight on x_0 (the report's P_0 is this P_0 + Q), so that 1/2 x_0' P_0 x_0 is
// the unconstrained MPC's optimal cost.
//
// The recursion (eq. 2.43-2.44; the report's eq. 2.44 has a stray z):
//   P_N = Q_N
//   S_t = R_t + B' P_{t+1} B
//   K_t = -S_t^{-1} B' P_{t+1} A                                    t = N-1..0
//   P_t = Q_t + K_t' R_t K_t + (A + B K_t)' P_{t+1} (A + B K_t)     t = N-1..1, Q_0 := 0 at t = 0
// P_t is updated in the Joseph-like form above, which equals eq. 2.43 at the optimal K_t but
// keeps P_t symmetric positive semidefinite in floating point.
#include <string>
#include <vector>

#include "epc/mpc/problem.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

struct LqrGains {
  /// N + 1 entries, nx x nx: V_t(z) = 1/2 z' P[t] z is the optimal cost-to-go from x_t = z,
  /// including the weight of x_t itself for t >= 1 (none for t = 0, see above).
  std::vector<Mat> P;
  /// N entries, nu x nx: the optimal law u_t = K[t] x_t.
  std::vector<Mat> K;
  /// Empty on success; otherwise what was wrong (sizes, a step whose R_t + B'P_{t+1}B is not
  /// positive definite) and P, K are empty.
  std::string error;

  bool ok() const { return error.empty(); }
};

/// The recursion above with time-varying weights. A: nx x nx, B: nx x nu; Q: N entries with
/// Q[k] (nx x nx, symmetric PSD) weighting x_{k+1} (MpcProblem's convention); R: N entries
/// with R[k] (nu x nu, symmetric) weighting u_k. N = Q.size() >= 1. Allocates.
LqrGains finite_horizon_lqr(const Mat& A, const Mat& B, const std::vector<Mat>& Q,
                            const std::vector<Mat>& R);

/// Time-invariant weights: Q on x_1..x_{N-1}, Qf on x_N, R on every input (the report's
/// eq. 2.38 up to the x_0 term and the factor 1/2). Allocates.
LqrGains finite_horizon_lqr(const Mat& A, const Mat& B, const Mat& Q, const Mat& R, const Mat& Qf,
                            int N);

/// The LQR of an MPC problem's dynamics and weights; its constraints are ignored. K[0] is the
/// first-input gain of the unconstrained MPC: u_0 = K[0] x for regulation to the origin from x.
/// Allocates.
LqrGains finite_horizon_lqr(const MpcProblem& problem);

}  // namespace epc::compiler
