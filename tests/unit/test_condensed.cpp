// The condensed QP (eq. 2.28-2.30) against a direct, uncondensed evaluation of the
// MPC cost and constraints of eq. 2.27 by forward simulation.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "epc/compiler/config.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc {
namespace {

Mat random_matrix(std::mt19937& rng, int r, int c, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  Mat M(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) M(i, j) = n(rng);
  return M;
}

Mat random_psd(std::mt19937& rng, int n, bool definite) {
  const Mat L = random_matrix(rng, n, definite ? n : std::max(1, n - 1));
  Mat P = L * L.transpose();
  if (definite) P += 0.1 * Mat::Identity(n, n);
  return P;
}

// A random problem with time-varying weights and box plus polytopic rows on random steps.
MpcProblem random_problem(std::mt19937& rng) {
  std::uniform_int_distribution<int> dnx(2, 6), dnu(1, 3), dN(1, 12), coin(0, 1);
  const int nx = dnx(rng), nu = dnu(rng), N = dN(rng);
  Mat A = random_matrix(rng, nx, nx, 0.4) + Mat::Identity(nx, nx);
  MpcProblem p = MpcProblem::create(A, random_matrix(rng, nx, nu), N, 0.05);
  for (int k = 0; k < N; ++k) {
    p.Q[k] = random_psd(rng, nx, coin(rng) == 1);
    p.R[k] = random_psd(rng, nu, true);
  }
  std::uniform_int_distribution<int> dix(0, nx - 1), diu(0, nu - 1);
  p.add_state_box(dix(rng), -1.0, 2.0);
  p.add_input_box(diu(rng), -3.0, 1.5);
  std::uniform_int_distribution<int> dstep_x(1, N), dstep_u(0, N - 1);
  for (int i = 0; i < 4; ++i) {
    p.add_state_row(dstep_x(rng), random_matrix(rng, nx, 1), 0.7);
    p.add_input_row(dstep_u(rng), random_matrix(rng, nu, 1), 0.3);
  }
  EXPECT_EQ(p.validate(), "");
  return p;
}

double rel(double a, double b) {
  return std::abs(a - b) / std::max(1.0, std::abs(b));
}

TEST(Condensed, CostAndConstraintsEqualTheUncondensedProblem) {
  std::mt19937 rng(20261213);
  for (int trial = 0; trial < 300; ++trial) {
    const MpcProblem p = random_problem(rng);
    const CondensedMpc mpc(p);
    ASSERT_EQ(mpc.n(), p.N * p.nu);
    ASSERT_EQ(mpc.m(), p.state_constraint_count() + p.input_constraint_count());

    MpcParameters th = MpcParameters::nominal(p);
    th.r = random_matrix(rng, p.N * p.nx, 1);
    th.c = random_matrix(rng, p.nx, 1, 0.3);
    th.uref = random_matrix(rng, p.N * p.nu, 1);
    th.gx = random_matrix(rng, mpc.mx(), 1);
    th.gu = random_matrix(rng, mpc.mu(), 1);
    ASSERT_EQ(mpc.check_parameters(th), nullptr);
    const Vec U = random_matrix(rng, mpc.n(), 1);

    // Forward simulation of eq. 2.25 from x_0 = 0 and the stage costs of eq. 2.27.
    double cost = 0.0;
    Vec x = Vec::Zero(p.nx);
    Vec viol_x(mpc.mx()), viol_u(mpc.mu());
    int ox = 0, ou = 0;
    for (int k = 0; k < p.N; ++k) {
      const Vec u = U.segment(k * p.nu, p.nu);
      x = p.A * x + p.B * u + th.c;
      const Vec ex = x - th.r.segment(k * p.nx, p.nx);
      const Vec eu = u - th.uref.segment(k * p.nu, p.nu);
      cost += 0.5 * ex.dot(p.Q[k] * ex) + 0.5 * eu.dot(p.R[k] * eu);
      const Index rx = p.Gx[k].rows(), ru = p.Gu[k].rows();
      viol_x.segment(ox, rx) = p.Gx[k] * x - th.gx.segment(ox, rx);
      viol_u.segment(ou, ru) = p.Gu[k] * u - th.gu.segment(ou, ru);
      ox += static_cast<int>(rx);
      ou += static_cast<int>(ru);
    }

    Vec h(mpc.n()), gamma(mpc.m());
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    const double condensed = 0.5 * U.dot(mpc.H() * U) + h.dot(U) + mpc.cost_constant(th);
    EXPECT_LT(rel(condensed, cost), 1e-10) << "trial " << trial;

    const Vec g = mpc.Gamma() * U - gamma;
    EXPECT_LT((g.head(mpc.mx()) - viol_x).cwiseAbs().maxCoeff(), 1e-10 * (1 + viol_x.norm()));
    EXPECT_LT((g.tail(mpc.mu()) - viol_u).cwiseAbs().maxCoeff(), 1e-10 * (1 + viol_u.norm()));

    Vec xp(p.N * p.nx);
    mpc.predict(U, th.c, xp);
    EXPECT_LT((xp.tail(p.nx) - x).norm(), 1e-10 * (1 + x.norm()));
  }
}

TEST(Condensed, RunTimeQuantitiesStayOutOfHAndGamma) {
  // Two condensations of the same problem agree on H and Gamma; changing any parameter
  // changes only h and gamma, which are linear in (r, c, uref, gx, gu).
  std::mt19937 rng(7);
  const MpcProblem p = random_problem(rng);
  const CondensedMpc mpc(p);
  MpcParameters a = MpcParameters::nominal(p), b = a, sum = a;
  a.r = random_matrix(rng, p.N * p.nx, 1);
  a.c = random_matrix(rng, p.nx, 1);
  b.uref = random_matrix(rng, p.N * p.nu, 1);
  b.gx = random_matrix(rng, mpc.mx(), 1);
  b.gu = random_matrix(rng, mpc.mu(), 1);
  a.gx.setZero();
  a.gu.setZero();
  sum.r = a.r + b.r;
  sum.c = a.c + b.c;
  sum.uref = a.uref + b.uref;
  sum.gx = a.gx + b.gx;
  sum.gu = a.gu + b.gu;
  Vec ha(mpc.n()), hb(mpc.n()), hs(mpc.n()), ga(mpc.m()), gb(mpc.m()), gs(mpc.m());
  mpc.linear_term(a, ha);
  mpc.linear_term(b, hb);
  mpc.linear_term(sum, hs);
  mpc.bounds(a, ga);
  mpc.bounds(b, gb);
  mpc.bounds(sum, gs);
  EXPECT_LT((ha + hb - hs).norm(), 1e-10 * (1 + hs.norm()));
  EXPECT_LT((ga + gb - gs).norm(), 1e-10 * (1 + gs.norm()));
}

TEST(Condensed, DefaultOuterLoopProblemFromDatasets) {
  using namespace epc::compiler;
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  const ProblemConfig c = load_problem_config(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml");
  const MpcProblem p = build_problem(c, v.params);
  EXPECT_EQ(p.validate(), "");
  const CondensedMpc mpc(p);
  EXPECT_EQ(mpc.n(), 3 * c.horizon);
  // Input box on three axes, both sides, every step; vx and vy boxes on every state.
  EXPECT_EQ(mpc.mu(), 6 * c.horizon);
  EXPECT_EQ(mpc.mx(), 4 * c.horizon);
  EXPECT_TRUE(mpc.H().isApprox(mpc.H().transpose(), 1e-14));
  Eigen::LLT<Mat> llt(mpc.H());
  EXPECT_EQ(llt.info(), Eigen::Success);
  // The double integrator discretized exactly: p+ = p + dt v + dt^2/2 u.
  EXPECT_NEAR(p.B(0, 0), 0.5 * c.dt * c.dt, 1e-15);
  EXPECT_NEAR(p.A(0, 3), c.dt, 1e-15);
  EXPECT_EQ(p.gu[0](0), 14.6);
}

TEST(Condensed, RejectsParametersOfTheWrongShapeOrNonFinite) {
  std::mt19937 rng(3);
  const MpcProblem p = random_problem(rng);
  const CondensedMpc mpc(p);
  MpcParameters th = MpcParameters::nominal(p);
  EXPECT_EQ(mpc.check_parameters(th), nullptr);
  MpcParameters bad = th;
  bad.r.resize(bad.r.size() + 1);
  bad.r.setZero();
  EXPECT_NE(mpc.check_parameters(bad), nullptr);
  bad = th;
  bad.c(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(mpc.check_parameters(bad), nullptr);
  bad = th;
  bad.gx.resize(0);
  if (mpc.mx() > 0) {
    EXPECT_NE(mpc.check_parameters(bad), nullptr);
  }
}

TEST(Condensed, ProblemValidationNamesTheBadField) {
  MpcProblem p = MpcProblem::create(Mat::Identity(2, 2), Mat::Ones(2, 1), 3, 0.1);
  p.set_weights(Mat::Identity(2, 2), Mat::Identity(1, 1));
  EXPECT_EQ(p.validate(), "");
  p.R[1](0, 0) = 0.0;
  EXPECT_NE(p.validate().find("R[1]"), std::string::npos) << p.validate();
  p.R[1](0, 0) = 1.0;
  p.Q[2](0, 1) = 5.0;
  EXPECT_NE(p.validate().find("Q[3]"), std::string::npos) << p.validate();
}

}  // namespace
}  // namespace epc
