#include "epc/compiler/tune/lqr.hpp"

#include <Eigen/Cholesky>

namespace epc::compiler {

LqrGains finite_horizon_lqr(const Mat& A, const Mat& B, const std::vector<Mat>& Q,
                            const std::vector<Mat>& R) {
  LqrGains out;
  const Index nx = A.rows();
  const Index nu = B.cols();
  const int N = static_cast<int>(Q.size());
  if (N < 1) {
    out.error = "horizon: expected at least one step (Q has no entries)";
    return out;
  }
  if (A.cols() != nx || B.rows() != nx || nx == 0 || nu == 0) {
    out.error = "A, B: expected A nx x nx and B nx x nu with nx, nu >= 1";
    return out;
  }
  if (!A.allFinite() || !B.allFinite()) {
    out.error = "A, B: expected finite entries";
    return out;
  }
  if (R.size() != Q.size()) {
    out.error = "R: expected as many entries as Q (" + std::to_string(N) + ")";
    return out;
  }
  for (int k = 0; k < N; ++k) {
    if (Q[k].rows() != nx || Q[k].cols() != nx) {
      out.error = "Q[" + std::to_string(k) + "]: expected nx x nx";
      return out;
    }
    if (R[k].rows() != nu || R[k].cols() != nu) {
      out.error = "R[" + std::to_string(k) + "]: expected nu x nu";
      return out;
    }
    if (!Q[k].allFinite() || !R[k].allFinite()) {
      out.error =
          "Q[" + std::to_string(k) + "], R[" + std::to_string(k) + "]: expected finite entries";
      return out;
    }
  }

  out.P.assign(static_cast<std::size_t>(N + 1), Mat());
  out.K.assign(static_cast<std::size_t>(N), Mat());
  out.P[N] = 0.5 * (Q[N - 1] + Q[N - 1].transpose());  // P_N = Q_N
  for (int t = N - 1; t >= 0; --t) {
    const Mat& Pn = out.P[t + 1];
    const Mat PB = Pn * B;
    Mat S = R[t] + B.transpose() * PB;  // eq. 2.42's R + B'P_{t+1}B
    S = 0.5 * (S + S.transpose()).eval();
    const Eigen::LLT<Mat> llt(S);
    if (llt.info() != Eigen::Success) {
      out.P.clear();
      out.K.clear();
      out.error = "R + B'P B is not positive definite at step " + std::to_string(t);
      return out;
    }
    out.K[t] = -llt.solve(PB.transpose() * A);  // eq. 2.44
    const Mat Acl = A + B * out.K[t];
    // eq. 2.43 in Joseph form; the weight of x_t is Q[t-1] (none at t = 0).
    Mat P = out.K[t].transpose() * R[t] * out.K[t] + Acl.transpose() * Pn * Acl;
    if (t >= 1) P += Q[t - 1];
    out.P[t] = 0.5 * (P + P.transpose());
  }
  return out;
}

LqrGains finite_horizon_lqr(const Mat& A, const Mat& B, const Mat& Q, const Mat& R, const Mat& Qf,
                            int N) {
  if (N < 1) {
    LqrGains out;
    out.error = "horizon: expected N >= 1, got " + std::to_string(N);
    return out;
  }
  std::vector<Mat> Qs(static_cast<std::size_t>(N), Q);
  Qs.back() = Qf;
  return finite_horizon_lqr(A, B, Qs, std::vector<Mat>(static_cast<std::size_t>(N), R));
}

LqrGains finite_horizon_lqr(const MpcProblem& problem) {
  return finite_horizon_lqr(problem.A, problem.B, problem.Q, problem.R);
}

}  // namespace epc::compiler
