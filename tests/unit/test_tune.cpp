// Gain tuning (report section 2.5.1): the finite-horizon LQR of eq. 2.43-2.44 against a
// batch least-squares solution, the project's condensed MPC and the infinite-horizon DARE
// (symplectic eigenvectors); the analytic gradient of the eq. 2.45 fit against central
// differences; and the fit itself recovering weights whose gain is known.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <array>
#include <cmath>
#include <random>

#include "epc/compiler/config.hpp"
#include "epc/compiler/tune/gain_fit.hpp"
#include "epc/compiler/tune/lqr.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/inner_loop.hpp"
#include "epc/mpc/condensed.hpp"
#include "support/trials.hpp"

namespace epc::compiler {
namespace {

using test::trials;

Mat random_matrix(std::mt19937& rng, Index r, Index c, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  Mat M(r, c);
  for (Index i = 0; i < r; ++i)
    for (Index j = 0; j < c; ++j) M(i, j) = n(rng);
  return M;
}

Mat random_psd(std::mt19937& rng, Index n, bool definite) {
  const Mat L = random_matrix(rng, n, definite ? n : std::max<Index>(1, n - 1));
  Mat P = L * L.transpose();
  if (definite) P += 0.1 * Mat::Identity(n, n);
  return P;
}

// A random system whose powers stay moderate over the horizons used (spectral radius about
// 1.3 at most), so that the batch reference stays well conditioned.
Mat random_dynamics(std::mt19937& rng, Index nx) {
  return Mat::Identity(nx, nx) + random_matrix(rng, nx, nx, 0.25 / std::sqrt(double(nx)));
}

double max_abs(const Mat& M) {
  return M.size() == 0 ? 0.0 : M.cwiseAbs().maxCoeff();
}
double rel_diff(const Mat& a, const Mat& b) {
  return max_abs(a - b) / std::max(max_abs(b), 1e-300);
}

Vec log_uniform(std::mt19937& rng, Index n, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  Vec v(n);
  for (Index i = 0; i < n; ++i) v(i) = std::exp(u(rng));
  return v;
}

ProblemConfig outer_loop_config() {
  return load_problem_config(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml");
}
VehicleParams hexarotor() {
  return load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml").params;
}
MpcProblem inner_loop_problem(const VehicleParams& v, double dt, int N) {
  const InnerLoopModel model(v);
  const DiscreteAffineModel d = discretize(model, Vec::Zero(6), model.hover_input(), dt);
  return MpcProblem::create(d.A, d.B, N, dt);
}

// ---- Finite-horizon LQR --------------------------------------------------------------------

TEST(TuneLqr, GainsEqualTheBatchLeastSquaresSolution) {
  // The same finite-horizon problem solved without dynamic programming: stack the
  // predictions x_k = A^k x_0 + sum_{j<k} A^{k-1-j} B u_j (k = 1..N), minimise the quadratic
  // in U = (u_0..u_{N-1}) in closed form; U = G x_0 with G = -H^{-1} F.
  std::mt19937 rng(2451);
  std::uniform_int_distribution<int> dnx(1, 6), dnu(1, 3), dN(1, 15), coin(0, 1);
  for (int trial = 0; trial < trials(200); ++trial) {
    const int nx = dnx(rng), nu = dnu(rng), N = dN(rng);
    const Mat A = random_dynamics(rng, nx);
    const Mat B = random_matrix(rng, nx, nu);
    std::vector<Mat> Q(N), R(N);
    for (int k = 0; k < N; ++k) {
      Q[k] = random_psd(rng, nx, coin(rng) == 1);
      R[k] = random_psd(rng, nu, true);
    }
    const LqrGains lqr = finite_horizon_lqr(A, B, Q, R);
    ASSERT_TRUE(lqr.ok()) << lqr.error;
    ASSERT_EQ(lqr.K.size(), std::size_t(N));
    ASSERT_EQ(lqr.P.size(), std::size_t(N + 1));

    Mat Phi(N * nx, nx), Gam = Mat::Zero(N * nx, N * nu), Qb = Mat::Zero(N * nx, N * nx),
                         Rb = Mat::Zero(N * nu, N * nu);
    Mat Ak = Mat::Identity(nx, nx);
    for (int k = 1; k <= N; ++k) {
      Ak = A * Ak;
      Phi.middleRows((k - 1) * nx, nx) = Ak;
      Mat Ap = Mat::Identity(nx, nx);  // A^{k-1-j}, j from k-1 down
      for (int j = k - 1; j >= 0; --j) {
        Gam.block((k - 1) * nx, j * nu, nx, nu) = Ap * B;
        Ap = A * Ap;
      }
      Qb.block((k - 1) * nx, (k - 1) * nx, nx, nx) = Q[k - 1];
      Rb.block((k - 1) * nu, (k - 1) * nu, nu, nu) = R[k - 1];
    }
    const Mat H = Gam.transpose() * Qb * Gam + Rb;
    const Mat F = Gam.transpose() * Qb * Phi;
    const Mat G = -H.ldlt().solve(F);
    EXPECT_LT(rel_diff(lqr.K[0], G.topRows(nu)), 1e-9) << "trial " << trial;

    // Every later gain along the optimal prediction: u_t = K_t x_t with x_t = (Phi + Gam G)_t.
    const Mat X = Phi + Gam * G;
    for (int t = 1; t < N; ++t) {
      const Mat lhs = G.middleRows(t * nu, nu);
      EXPECT_LT(max_abs(lhs - lqr.K[t] * X.middleRows((t - 1) * nx, nx)),
                1e-9 * std::max(1.0, max_abs(lhs)))
          << "trial " << trial << " t " << t;
    }
    // The optimal cost 1/2 x0'(Phi'Qb Phi - F'H^{-1}F)x0 = 1/2 x0' P_0 x0 (no weight on x_0).
    const Mat P0 = Phi.transpose() * Qb * Phi + F.transpose() * G;
    EXPECT_LT(rel_diff(lqr.P[0], P0), 1e-9) << "trial " << trial;
  }
}

TEST(TuneLqr, FirstInputOfTheUnconstrainedCondensedMpcIsK0) {
  // The project's MPC in its deviation coordinates (closed_loop.cpp outer_loop_parameters):
  // at state x, regulating to the origin means r_k = -x, c = (A - I) x, uref = 0, and the
  // unconstrained optimum U = -H^{-1} h. Its first input must be K_0 x, every later input
  // K_t x_t along the prediction, and the optimal cost 1/2 x'P_0 x.
  std::mt19937 rng(9081);
  std::uniform_int_distribution<int> dnx(1, 6), dnu(1, 3), dN(1, 12), coin(0, 1);
  std::vector<MpcProblem> problems;
  // The default outer-loop problem itself: H and h do not depend on its constraints.
  problems.push_back(build_problem(outer_loop_config(), hexarotor()));
  for (int trial = 0; trial < trials(100); ++trial) {
    const int nx = dnx(rng), nu = dnu(rng), N = dN(rng);
    MpcProblem p = MpcProblem::create(random_dynamics(rng, nx), random_matrix(rng, nx, nu), N, 0.1);
    for (int k = 0; k < N; ++k) {
      p.Q[k] = random_psd(rng, nx, coin(rng) == 1);
      p.R[k] = random_psd(rng, nu, true);
    }
    ASSERT_EQ(p.validate(), "");
    problems.push_back(p);
  }
  for (std::size_t i = 0; i < problems.size(); ++i) {
    const MpcProblem& p = problems[i];
    const CondensedMpc mpc(p);
    const LqrGains lqr = finite_horizon_lqr(p);
    ASSERT_TRUE(lqr.ok()) << lqr.error;

    // h as a linear map of x: h = h_r r + h_c c with r = -(1 (x) I) x, c = (A - I) x.
    Mat tile(p.N * p.nx, p.nx);
    for (int k = 0; k < p.N; ++k) tile.middleRows(k * p.nx, p.nx) = Mat::Identity(p.nx, p.nx);
    const Mat L = -mpc.h_r() * tile + mpc.h_c() * (p.A - Mat::Identity(p.nx, p.nx));
    const Mat gain = -mpc.H().ldlt().solve(L);
    EXPECT_LT(rel_diff(lqr.K[0], gain.topRows(p.nu)), 1e-9) << "problem " << i;

    // The same through the parameters and the condensed problem's own maps.
    const Vec x = random_matrix(rng, p.nx, 1);
    MpcParameters th = MpcParameters::nominal(p);
    th.r = -tile * x;
    th.c = (p.A - Mat::Identity(p.nx, p.nx)) * x;
    Vec h(mpc.n());
    mpc.linear_term(th, h);
    const Vec U = -mpc.H().ldlt().solve(h);
    Vec xs(p.N * p.nx);
    mpc.predict(U, th.c, xs);
    for (int t = 0; t < p.N; ++t) {
      const Vec xt = t == 0 ? x : Vec(xs.segment((t - 1) * p.nx, p.nx) + x);  // absolute
      EXPECT_LT((U.segment(t * p.nu, p.nu) - lqr.K[t] * xt).norm(), 1e-9 * std::max(1.0, U.norm()))
          << "problem " << i << " t " << t;
    }
    const double cost = 0.5 * U.dot(mpc.H() * U) + h.dot(U) + mpc.cost_constant(th);
    const double value = 0.5 * x.dot(lqr.P[0] * x);
    EXPECT_LT(std::abs(cost - value), 1e-9 * std::max(1.0, std::abs(value))) << "problem " << i;
  }
}

// The stabilizing DARE solution from the stable invariant subspace of the symplectic matrix
// (Pappas, Laub, Sandell 1980), an algorithm that shares nothing with the recursion. Its
// accuracy degrades with the condition number of the basis' top block, returned in `cond`.
Mat dare_by_symplectic_eigenvectors(const Mat& A, const Mat& B, const Mat& Q, const Mat& R,
                                    double& cond) {
  const Index n = A.rows();
  const Mat Ait = A.inverse().transpose();
  const Mat G = B * R.ldlt().solve(B.transpose());
  Mat Z(2 * n, 2 * n);
  Z << A + G * Ait * Q, -G * Ait, -Ait * Q, Ait;
  const Eigen::EigenSolver<Mat> es(Z);
  Eigen::MatrixXcd U(2 * n, n);
  Index c = 0;
  for (Index i = 0; i < 2 * n; ++i)
    if (std::abs(es.eigenvalues()(i)) < 1.0 && c < n) U.col(c++) = es.eigenvectors().col(i);
  EXPECT_EQ(c, n) << "no dichotomy of the symplectic spectrum";
  const Eigen::JacobiSVD<Eigen::MatrixXcd> svd(U.topRows(n));
  cond = svd.singularValues()(0) / svd.singularValues()(n - 1);
  const Eigen::MatrixXcd P = U.bottomRows(n) * U.topRows(n).inverse();
  return P.real();
}

TEST(TuneLqr, LongHorizonGainApproachesTheDareGain) {
  std::mt19937 rng(777);
  std::uniform_int_distribution<int> dnx(1, 5), dnu(1, 3);
  std::vector<std::array<Mat, 4>> cases;  // A, B, Q, R
  {
    // The default outer-loop problem's dynamics and weights.
    const MpcProblem p = build_problem(outer_loop_config(), hexarotor());
    cases.push_back({p.A, p.B, p.Q[0], p.R[0]});
  }
  for (int trial = 0; trial < trials(40); ++trial) {
    const int nx = dnx(rng), nu = dnu(rng);
    cases.push_back({random_dynamics(rng, nx), random_matrix(rng, nx, nu),
                     random_psd(rng, nx, true), random_psd(rng, nu, true)});
  }
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& [A, B, Q, R] = cases[i];
    double cond = 0;
    const Mat P = dare_by_symplectic_eigenvectors(A, B, Q, R, cond);
    const Mat K_inf = -(R + B.transpose() * P * B).ldlt().solve(B.transpose() * P * A);
    const LqrGains lqr = finite_horizon_lqr(A, B, Q, R, Q, 600);
    ASSERT_TRUE(lqr.ok()) << lqr.error;
    // The reference is as accurate as its eigenvector basis is conditioned.
    const double tol = 1e-10 * std::max(1.0, cond);
    EXPECT_LT(rel_diff(lqr.K[0], K_inf), tol) << "case " << i << " cond " << cond;
    // P_1 carries the weight of x_1 like the DARE's P; P_0 has none (lqr.hpp).
    EXPECT_LT(rel_diff(lqr.P[1], P), tol) << "case " << i << " cond " << cond;
    EXPECT_LT(rel_diff(lqr.P[0] + Q, P), tol) << "case " << i << " cond " << cond;
    // And P_1 is a fixed point of the DARE itself, to rounding.
    const Mat& P1 = lqr.P[1];
    const Mat PB = P1 * B;
    const Mat residual =
        Q + A.transpose() * P1 * A -
        A.transpose() * PB * (R + B.transpose() * PB).ldlt().solve(PB.transpose() * A) - P1;
    EXPECT_LT(max_abs(residual), 1e-10 * max_abs(P1)) << "case " << i;
  }
}

TEST(TuneLqr, BadArgumentsAreReportedNotThrown) {
  const Mat A = Mat::Identity(2, 2), B = Mat::Ones(2, 1);
  EXPECT_FALSE(
      finite_horizon_lqr(A, B, Mat::Identity(2, 2), Mat::Identity(1, 1), Mat::Identity(2, 2), 0)
          .ok());
  EXPECT_FALSE(
      finite_horizon_lqr(A, B, Mat::Identity(3, 3), Mat::Identity(1, 1), Mat::Identity(3, 3), 3)
          .ok());
  // R = -1 with P = 0 on a zero-weight problem: S is not positive definite.
  const LqrGains bad =
      finite_horizon_lqr(A, B, Mat::Zero(2, 2), -Mat::Identity(1, 1), Mat::Zero(2, 2), 2);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.error.find("positive definite"), std::string::npos) << bad.error;
}

// ---- PD gains as a state feedback ---------------------------------------------------------

TEST(TunePd, OuterAndInnerLoopFeedbackOfPerAxisPdGains) {
  const Vec kp = (Vec(3) << 4.0, 5.0, 6.5).finished();
  const Vec kd = (Vec(3) << 3.0, 2.5, 4.0).finished();
  // Outer loop: u = a = -kp p - kd v, written out by hand.
  const MpcProblem outer = build_problem(outer_loop_config(), hexarotor());
  const PdFeedback po = pd_state_feedback(outer, kp, kd);
  ASSERT_TRUE(po.ok()) << po.error;
  Mat expected = Mat::Zero(3, 6);
  for (int a = 0; a < 3; ++a) {
    expected(a, a) = -kp(a);
    expected(a, 3 + a) = -kd(a);
  }
  EXPECT_LT(max_abs(po.K - expected), 1e-9);

  // Inner loop with a full (non-diagonal) inertia: tau = J (-kp e - kd w).
  VehicleParams v = hexarotor();
  v.inertia << 0.09, 0.004, -0.002, 0.004, 0.08, 0.003, -0.002, 0.003, 0.15;
  const MpcProblem inner = inner_loop_problem(v, 0.01, 10);
  const PdFeedback pi = pd_state_feedback(inner, kp, kd);
  ASSERT_TRUE(pi.ok()) << pi.error;
  Mat pd(3, 6);
  pd << kp.asDiagonal().toDenseMatrix(), kd.asDiagonal().toDenseMatrix();
  EXPECT_LT(rel_diff(pi.K, -v.inertia * pd), 1e-8);
  EXPECT_LT(rel_diff(pi.input_map, v.inertia), 1e-8);

  // The full-state model is no chain of double integrators per input.
  const auto full = make_model("full_state", hexarotor());
  const DiscreteAffineModel d = discretize(*full, Vec::Zero(full->nx()), full->hover_input(), 0.02);
  const PdFeedback pf = pd_state_feedback(d.A, d.B, 0.02, Vec::Ones(4), Vec::Ones(4));
  EXPECT_FALSE(pf.ok());
  EXPECT_NE(pf.error.find("double integrators"), std::string::npos) << pf.error;
  // A double integrator whose input also pushes the position directly is not one either.
  Mat B = outer.B;
  B(0, 1) += 0.01;
  EXPECT_FALSE(pd_state_feedback(outer.A, B, outer.dt, kp, kd).ok());
}

// ---- The fit of eq. 2.45 -------------------------------------------------------------------

TEST(TuneGainFit, DerivativesMatchCentralDifferences) {
  // First and second derivatives of K_0 and J in the log-weights, against central differences
  // of the value (and of the first derivatives) on random systems, weights, masks and K_des.
  std::mt19937 rng(4545);
  std::uniform_int_distribution<int> dnx(1, 5), dnu(1, 3), dN(1, 12), coin(0, 1);
  for (int trial = 0; trial < trials(40); ++trial) {
    const int nx = dnx(rng), nu = dnu(rng), N = dN(rng);
    const Mat A = random_dynamics(rng, nx), B = random_matrix(rng, nx, nu);
    DiagonalWeights w;
    w.state = log_uniform(rng, nx, 0.1, 10);
    w.input = log_uniform(rng, nu, 0.1, 10);
    if (coin(rng) == 1) w.terminal = log_uniform(rng, nx, 0.1, 10);
    const Mat K_des = random_matrix(rng, nu, nx);
    GainFitOptions options;
    options.eps_relative = coin(rng) == 1 ? 1e-2 : 0.3;
    if (coin(rng) == 1) options.mask = (random_matrix(rng, nu, nx).array() > -0.5).cast<double>();
    const GainFitObjective f(A, B, N, K_des, w, options);
    ASSERT_EQ(f.error(), "");
    if (f.size() == 0) continue;
    // Away from the initial point, so that every weight differs from its start.
    const Vec z = f.initial_point() + random_matrix(rng, f.size(), 1, 0.5);
    std::vector<Mat> dK, d2K;
    Vec grad;
    Mat hess;
    f.gain(z, &dK, &d2K);
    const double J = f.value(z, f.eps(), &grad, &hess);
    ASSERT_TRUE(std::isfinite(J));
    EXPECT_LT(max_abs(hess - hess.transpose()), 1e-12 * std::max(1.0, max_abs(hess)));
    const double h = 1e-5;
    for (int a = 0; a < f.size(); ++a) {
      Vec zp = z, zm = z;
      zp(a) += h;
      zm(a) -= h;
      std::vector<Mat> dKp, dKm;
      Vec gp, gm;
      const Mat dK_fd = (f.gain(zp, &dKp) - f.gain(zm, &dKm)) / (2 * h);
      EXPECT_LT(max_abs(dK[a] - dK_fd), 1e-7 * std::max(1.0, max_abs(dK_fd)))
          << "trial " << trial << " variable " << a;
      const double g_fd = (f.value(zp, f.eps(), &gp) - f.value(zm, f.eps(), &gm)) / (2 * h);
      EXPECT_LT(std::abs(grad(a) - g_fd), 1e-6 * std::max(1.0, std::abs(g_fd)))
          << "trial " << trial << " variable " << a;
      const Vec h_fd = (gp - gm) / (2 * h);
      EXPECT_LT(max_abs(hess.col(a) - h_fd), 1e-5 * std::max(1.0, max_abs(h_fd)))
          << "trial " << trial << " Hessian column " << a;
      for (int b = 0; b <= a; ++b) {
        const Mat d2K_fd = (dKp[b] - dKm[b]) / (2 * h);
        EXPECT_LT(max_abs(d2K[a * (a + 1) / 2 + b] - d2K_fd), 1e-6 * std::max(1.0, max_abs(d2K_fd)))
            << "trial " << trial << " pair " << a << ", " << b;
      }
    }
  }
}

// Fits K_des = K_0(truth) from all-ones state weights and checks gain and weights. The
// initial input weights that the fit keeps fixed (its normalisation) are set to `scale` times
// the true ones, so the fitted weights must be `scale` times the truth.
void expect_recovery(const Mat& A, const Mat& B, int N, const DiagonalWeights& truth, double scale,
                     const std::string& what, const GainFitOptions& options = {}) {
  const LqrGains lqr = lqr_of_weights(A, B, N, truth);
  ASSERT_TRUE(lqr.ok()) << lqr.error;
  const Mat& K_des = lqr.K[0];
  DiagonalWeights init;
  init.state = Vec::Ones(truth.state.size());
  init.input = Vec::Ones(truth.input.size());
  if (truth.terminal.size() > 0) init.terminal = Vec::Ones(truth.terminal.size());
  const GainFitObjective probe(A, B, N, K_des, init);
  ASSERT_EQ(probe.error(), "");
  for (const FitVariable& v : probe.normalisation())
    init.input(v.index) = scale * truth.input(v.index);

  const GainFitResult r = fit_gains(A, B, N, K_des, init, options);
  ASSERT_EQ(r.error, "") << what;
  const double kmax = max_abs(K_des);
  EXPECT_LT(r.max_abs_error, 1e-6 * kmax) << what << ": " << r.message;
  EXPECT_LT(max_abs(r.K - K_des), 1e-6 * kmax) << what;
  // The gain of the returned weights, recomputed independently of the fitter's bookkeeping.
  EXPECT_LT(max_abs(lqr_of_weights(A, B, N, r.weights).K[0] - K_des), 1e-6 * kmax) << what;
  const Vec ratio_state = r.weights.state.cwiseQuotient(scale * truth.state);
  const Vec ratio_input = r.weights.input.cwiseQuotient(scale * truth.input);
  EXPECT_LT((ratio_state.array() - 1).abs().maxCoeff(), 1e-4)
      << what << "\n fitted " << r.weights.state.transpose() << "\n truth  "
      << (scale * truth.state).transpose();
  EXPECT_LT((ratio_input.array() - 1).abs().maxCoeff(), 1e-4)
      << what << "\n fitted " << r.weights.input.transpose() << "\n truth  "
      << (scale * truth.input).transpose();
}

TEST(TuneGainFit, RecoversTheWeightsOfAnLqrGain) {
  std::mt19937 rng(245);
  const MpcProblem outer = build_problem(outer_loop_config(), hexarotor());
  const MpcProblem inner = inner_loop_problem(hexarotor(), 0.02, 10);
  for (int trial = 0; trial < trials(8); ++trial) {
    DiagonalWeights truth;
    truth.state = log_uniform(rng, 6, 0.3, 30);
    truth.input = log_uniform(rng, 3, 0.03, 3);
    expect_recovery(outer.A, outer.B, outer.N, truth, trial % 2 == 0 ? 1.0 : 2.5,
                    "outer loop, trial " + std::to_string(trial));
    truth.state = log_uniform(rng, 6, 0.3, 30);
    truth.input = log_uniform(rng, 3, 0.3, 30);
    expect_recovery(inner.A, inner.B, inner.N, truth, 1.0,
                    "inner loop, trial " + std::to_string(trial));
  }
  // The limited-memory quasi-Newton variant reaches the same fit.
  {
    GainFitOptions lbfgs;
    lbfgs.exact_hessian = false;
    const DiagonalWeights truth{log_uniform(rng, 6, 0.3, 30), log_uniform(rng, 3, 0.03, 3), Vec()};
    expect_recovery(outer.A, outer.B, outer.N, truth, 1.0, "outer loop, L-BFGS", lbfgs);
  }
  // Coupled random systems: a single scale invariance, normalised by the first input weight.
  std::uniform_int_distribution<int> dnx(2, 4), dN(3, 10);
  for (int trial = 0; trial < trials(8); ++trial) {
    const int nx = dnx(rng), nu = 1 + trial % 2, N = dN(rng);
    const Mat A = random_dynamics(rng, nx), B = random_matrix(rng, nx, nu);
    DiagonalWeights truth;
    truth.state = log_uniform(rng, nx, 0.3, 3);
    truth.input = log_uniform(rng, nu, 0.3, 3);
    expect_recovery(A, B, N, truth, 1.0, "random system, trial " + std::to_string(trial));
  }
}

TEST(TuneGainFit, NormalisesOncePerDecoupledSubsystem) {
  // The outer loop decouples into three axes: K is invariant to each axis's own scale, so
  // each axis's input weight is held; a coupled system has one invariance only.
  const MpcProblem outer = build_problem(outer_loop_config(), hexarotor());
  DiagonalWeights w{Vec::Ones(6), Vec::Ones(3), Vec()};
  const GainFitObjective f(outer.A, outer.B, outer.N, -Mat::Ones(3, 6), w);
  ASSERT_EQ(f.normalisation().size(), 3u);
  EXPECT_EQ(f.size(), 6);
  // The invariance itself: scaling one axis's weights leaves K_0 as it is.
  DiagonalWeights s = w;
  s.state(1) *= 7;
  s.state(4) *= 7;
  s.input(1) *= 7;
  EXPECT_LT(max_abs(lqr_of_weights(outer.A, outer.B, outer.N, s).K[0] -
                    lqr_of_weights(outer.A, outer.B, outer.N, w).K[0]),
            1e-12);
  std::mt19937 rng(5);
  const GainFitObjective g(random_dynamics(rng, 4), random_matrix(rng, 4, 2), 5, Mat::Ones(2, 4),
                           DiagonalWeights{Vec::Ones(4), Vec::Ones(2), Vec()});
  EXPECT_EQ(g.normalisation().size(), 1u);
  EXPECT_EQ(g.size(), 5);
}

TEST(TuneGainFit, PdGainsNoLqrReproducesAreFittedToALocalMinimum) {
  // Lightly damped PD gains (kd^2 < 2 kp: below what any diagonal LQR on a double integrator
  // yields in continuous time): no exact fit; the fit must improve on its start, Ipopt must
  // succeed, and the end must be a local minimum of J.
  const ProblemConfig cfg = outer_loop_config();
  const MpcProblem p = build_problem(cfg, hexarotor());
  const PdFeedback pd = pd_state_feedback(p, Vec::Constant(3, 4.0), Vec::Constant(3, 1.0));
  ASSERT_TRUE(pd.ok()) << pd.error;
  const DiagonalWeights init{cfg.state_weight, cfg.input_weight, Vec()};
  const GainFitResult r = fit_gains(p.A, p.B, p.N, pd.K, init);
  ASSERT_EQ(r.error, "");
  EXPECT_TRUE(r.success) << r.message;
  EXPECT_LT(r.cost, r.initial_cost);
  EXPECT_LT(r.cost, r.starts.front().initial_cost);
  EXPECT_GT(r.max_abs_error, 1e-3 * r.scale) << "the case was meant not to be reproducible";
  // Local minimum: no coordinate step of the free log-weights lowers J.
  const GainFitObjective f(p.A, p.B, p.N, pd.K, init);
  Vec z(f.size());
  for (int j = 0; j < f.size(); ++j) {
    const FitVariable& v = f.variables()[j];
    z(j) = std::log(v.kind == FitVariable::Kind::kInput ? r.weights.input(v.index)
                                                        : r.weights.state(v.index));
  }
  const double J = f.value(z, f.eps());
  EXPECT_NEAR(J, r.cost, 1e-12 * std::max(1.0, J));
  for (int j = 0; j < f.size(); ++j)
    for (double step : {-1e-3, 1e-3}) {
      Vec zs = z;
      zs(j) += step;
      EXPECT_GE(f.value(zs, f.eps()), J - 1e-9 * r.scale) << "variable " << j << " step " << step;
    }
  // The fixed weights are the normalisation: every axis keeps its input weight.
  EXPECT_EQ(r.weights.input, cfg.input_weight);
}

TEST(TuneGainFit, MaskedAxesLeaveTheOtherWeightsAlone) {
  // Only the z axis is tuned: x and y keep their weights, z's gains match an LQR gain.
  const ProblemConfig cfg = outer_loop_config();
  const MpcProblem p = build_problem(cfg, hexarotor());
  DiagonalWeights truth{cfg.state_weight, cfg.input_weight, Vec()};
  truth.state(2) = 25.0;
  truth.state(5) = 4.0;
  const Mat K_des = lqr_of_weights(p.A, p.B, p.N, truth).K[0];
  GainFitOptions o;
  o.mask = Mat::Zero(3, 6);
  o.mask(2, 2) = o.mask(2, 5) = 1;
  o.free_state = {false, false, true, false, false, true};
  o.free_input = {false, false, true};
  const DiagonalWeights init{cfg.state_weight, cfg.input_weight, Vec()};
  const GainFitResult r = fit_gains(p.A, p.B, p.N, K_des, init, o);
  ASSERT_EQ(r.error, "");
  EXPECT_LT(r.max_abs_error, 1e-6 * max_abs(K_des.row(2)));
  for (int i : {0, 1, 3, 4}) EXPECT_EQ(r.weights.state(i), cfg.state_weight(i));
  EXPECT_EQ(r.weights.input, cfg.input_weight);
  EXPECT_NEAR(r.weights.state(2) / 25.0, 1.0, 1e-4);
  EXPECT_NEAR(r.weights.state(5) / 4.0, 1.0, 1e-4);
}

TEST(TuneGainFit, BadArgumentsAreReported) {
  const MpcProblem p = build_problem(outer_loop_config(), hexarotor());
  const DiagonalWeights w{Vec::Ones(6), Vec::Ones(3), Vec()};
  EXPECT_NE(fit_gains(p.A, p.B, p.N, Mat::Ones(2, 6), w).error, "");
  EXPECT_NE(
      fit_gains(p.A, p.B, p.N, Mat::Ones(3, 6), DiagonalWeights{Vec::Ones(6), Vec::Zero(3), Vec()})
          .error,
      "");
  GainFitOptions o;
  o.eps_relative = 0;
  EXPECT_NE(fit_gains(p.A, p.B, p.N, Mat::Ones(3, 6), w, o).error, "");
}

}  // namespace
}  // namespace epc::compiler
