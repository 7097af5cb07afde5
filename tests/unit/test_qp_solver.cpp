// Tests of the dense dual active-set QP solver: against Ipopt (an independent interior-point
// method), against problems whose optimum is known by construction, and on the KKT conditions
// directly; then infeasibility, warm starts, limits, invalid input and allocation.
#include <gtest/gtest.h>

#include "support/trials.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "epc/compiler/ipopt_qp.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "support/alloc_counter.hpp"
#include "support/problems.hpp"

namespace epc {
namespace {

using Rng = std::mt19937;

struct Qp {
  Mat H;
  Vec h;
  Mat Gamma;
  Vec gamma;
};

using test::randn;
using test::random_spd;
using test::uniform;
using test::uniform_int;

// Feasible random QP: gamma = Gamma x0 + positive slack around an interior point x0, rows of
// mixed scale, and the unconstrained minimum pushed far outside so that many rows are active.
Qp random_feasible_qp(Rng& rng, int n, int m, double cond) {
  Qp p;
  p.H = random_spd(rng, n, cond);
  p.Gamma = randn(rng, m, n);
  for (int i = 0; i < m; ++i) p.Gamma.row(i) *= std::pow(10.0, uniform(rng, -1.0, 1.0));
  const Vec x0 = randn(rng, n, 1);
  std::exponential_distribution<double> slack(2.0);
  p.gamma = p.Gamma * x0;
  for (int i = 0; i < m; ++i) p.gamma[i] += slack(rng) * p.Gamma.row(i).norm();
  const Vec x_free = x0 + uniform(rng, 1.0, 6.0) * randn(rng, n, 1);
  p.h = -p.H * x_free;
  return p;
}

// MPC-shaped QP: N steps of 3 inputs (accelerations), input boxes +-I and velocity boxes
// +-T U with T the (lower block-triangular) integrator, velocity-tracking cost.
Qp mpc_qp(Rng& rng, int steps, double dt, const Vec& v0, const Vec& v_ref, double u_max,
          double v_max) {
  const int n = 3 * steps;
  Mat t = Mat::Zero(n, n);
  for (int i = 0; i < steps; ++i)
    for (int j = 0; j <= i; ++j) t.block(3 * i, 3 * j, 3, 3) = dt * Mat::Identity(3, 3);
  (void)rng;
  Qp p;
  const double q_weight = 10.0;
  const double r_weight = 0.1;
  p.H = q_weight * t.transpose() * t + r_weight * Mat::Identity(n, n);
  Vec v0_rep(n), v_ref_rep(n);
  for (int i = 0; i < steps; ++i) {
    v0_rep.segment(3 * i, 3) = v0;
    v_ref_rep.segment(3 * i, 3) = v_ref;
  }
  p.h = -q_weight * t.transpose() * (v_ref_rep - v0_rep);
  p.Gamma.resize(4 * n, n);
  p.Gamma << Mat::Identity(n, n), -Mat::Identity(n, n), t, -t;
  p.gamma.resize(4 * n);
  p.gamma << Vec::Constant(n, u_max), Vec::Constant(n, u_max), Vec::Constant(n, v_max) - v0_rep,
      Vec::Constant(n, v_max) + v0_rep;
  return p;
}

Qp random_mpc_qp(Rng& rng, int steps) {
  Vec v0 = randn(rng, 3, 1);
  Vec v_ref = 4.0 * randn(rng, 3, 1);
  const double v_max = uniform(rng, 2.0, 4.0);
  v0 = v0.cwiseMax(-0.9 * v_max).cwiseMin(0.9 * v_max);
  return mpc_qp(rng, steps, uniform(rng, 0.05, 0.2), v0, v_ref, uniform(rng, 1.0, 5.0), v_max);
}

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

double rel_diff(double a, double b) {
  return std::abs(a - b) / std::max(1.0, std::abs(b));
}
double rel_diff(const Vec& a, const Vec& b) {
  return (a - b).norm() / std::max(1.0, b.norm());
}

// KKT conditions at the solver's answer, independent of any reference solver. Returns an
// empty string when they hold, else what failed.
std::string kkt_failure(const Qp& p, const DualActiveSetQp& qp) {
  const Vec& u = qp.solution();
  const Vec& lambda = qp.multipliers();
  const IndexSpan active = qp.active_set();
  const double scale =
      std::max({1.0, p.H.norm() * u.norm(), p.h.norm(), p.Gamma.norm() * lambda.norm()});
  const Vec stationarity = p.H * u + p.h + p.Gamma.transpose() * lambda;
  if (stationarity.lpNorm<Eigen::Infinity>() > 1e-9 * scale)
    return "stationarity " + std::to_string(stationarity.lpNorm<Eigen::Infinity>());
  const Vec slack = p.Gamma * u - p.gamma;
  std::vector<bool> is_active(static_cast<std::size_t>(p.gamma.size()), false);
  for (int k = 0; k < active.size; ++k) {
    if (k > 0 && active[k] <= active[k - 1]) return "active set not sorted and unique";
    is_active[static_cast<std::size_t>(active[k])] = true;
  }
  for (Index i = 0; i < p.gamma.size(); ++i) {
    const double tol = qp.settings().feasibility_tol * std::max(1.0, std::abs(p.gamma[i]));
    if (slack[i] > tol + 1e-12 * scale) return "row " + std::to_string(i) + " violated";
    if (lambda[i] < 0.0) return "negative multiplier on row " + std::to_string(i);
    if (!is_active[static_cast<std::size_t>(i)] && lambda[i] != 0.0)
      return "inactive row with a multiplier";
    if (std::abs(lambda[i] * slack[i]) > 1e-9 * scale)
      return "complementarity on row " + std::to_string(i);
  }
  if (active.size > 0) {
    Mat ga(active.size, p.Gamma.cols());
    for (int k = 0; k < active.size; ++k) ga.row(k) = p.Gamma.row(active[k]).normalized();
    const Vec sv = Eigen::JacobiSVD<Mat>(ga).singularValues();
    if (sv[sv.size() - 1] < 1e-10 * sv[0]) return "active rows are dependent";
  }
  const double f = 0.5 * u.dot(p.H * u) + p.h.dot(u);
  if (rel_diff(qp.objective(), f) > 1e-12) return "objective() disagrees with the solution";
  return {};
}

struct Agreement {
  int solved = 0;
  double worst_objective = 0.0;
  double worst_solution = 0.0;
};

// Solves p with both solvers and checks agreement and KKT. Returns false on a failure already
// reported through gtest.
void expect_matches_ipopt(const Qp& p, Agreement& agreement, const std::string& what) {
  DualActiveSetQp qp(static_cast<int>(p.H.rows()), static_cast<int>(p.Gamma.rows()));
  ASSERT_TRUE(qp.setup(p.H, p.Gamma)) << what;
  ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal) << what;
  const std::string kkt = kkt_failure(p, qp);
  EXPECT_TRUE(kkt.empty()) << what << ": " << kkt;
  const compiler::IpoptQpResult ref = compiler::solve_qp_ipopt(p.H, p.h, p.Gamma, p.gamma);
  ASSERT_TRUE(ref.converged) << what << ": " << ref.message;
  const double df = rel_diff(qp.objective(), ref.objective);
  const double du = rel_diff(qp.solution(), ref.u);
  EXPECT_LE(df, 1e-7) << what;
  EXPECT_LE(du, 1e-7) << what;
  agreement.worst_objective = std::max(agreement.worst_objective, df);
  agreement.worst_solution = std::max(agreement.worst_solution, du);
  ++agreement.solved;
}

TEST(DualActiveSetQp, ToStringNamesEveryStatus) {
  EXPECT_STREQ(to_string(QpStatus::kOptimal), "optimal");
  EXPECT_STREQ(to_string(QpStatus::kInfeasible), "infeasible");
  EXPECT_STREQ(to_string(QpStatus::kIterationLimit), "iteration limit");
  EXPECT_STREQ(to_string(QpStatus::kInvalidInput), "invalid input");
  EXPECT_STREQ(to_string(QpStatus::kNotSetUp), "not set up");
}

TEST(DualActiveSetQp, RandomQpsMatchIpoptAndSatisfyKkt) {
  Rng rng(20240611);
  Agreement agreement;
  for (int trial = 0; trial < test::trials(900); ++trial) {
    int n, m;
    if (trial % 100 == 99) {
      n = uniform_int(rng, 50, 80);
      m = uniform_int(rng, 2 * n, 300);
    } else if (trial % 10 == 9) {
      n = uniform_int(rng, 20, 40);
      m = uniform_int(rng, n, 3 * n + 10);
    } else {
      n = uniform_int(rng, 1, 15);
      m = uniform_int(rng, 1, 4 * n + 5);
    }
    const double cond = std::pow(10.0, uniform(rng, 0.0, 4.0));
    const Qp p = random_feasible_qp(rng, n, m, cond);
    expect_matches_ipopt(p, agreement, "trial " + std::to_string(trial));
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(agreement.solved, test::trials(900));
  RecordProperty("worst_objective_rel", sci(agreement.worst_objective));
  RecordProperty("worst_solution_rel", sci(agreement.worst_solution));
}

TEST(DualActiveSetQp, MpcShapedQpsMatchIpoptAndSatisfyKkt) {
  Rng rng(77);
  Agreement agreement;
  for (int trial = 0; trial < test::trials(200); ++trial) {
    const int steps = trial % 20 == 19 ? uniform_int(rng, 15, 26) : uniform_int(rng, 1, 10);
    const Qp p = random_mpc_qp(rng, steps);
    expect_matches_ipopt(p, agreement, "mpc trial " + std::to_string(trial));
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(agreement.solved, test::trials(200));
  RecordProperty("worst_objective_rel", sci(agreement.worst_objective));
  RecordProperty("worst_solution_rel", sci(agreement.worst_solution));
}

// Optimum known by construction: pick x*, an active set A and lambda_A > 0, then set
// gamma_A = Gamma_A x*, strictly inactive bounds elsewhere, and h = -H x* - Gamma_A' lambda_A.
TEST(DualActiveSetQp, ConstructedQpsRecoverKnownSolutionAndActiveSet) {
  Rng rng(5);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = uniform_int(rng, 1, 30);
    const int m = uniform_int(rng, 1, 100);
    const int k = uniform_int(rng, 0, std::min(n, m));
    Qp p;
    p.H = random_spd(rng, n, std::pow(10.0, uniform(rng, 0.0, 3.0)));
    p.Gamma = randn(rng, m, n);
    const Vec x_star = randn(rng, n, 1);
    std::vector<int> rows(static_cast<std::size_t>(m));
    std::iota(rows.begin(), rows.end(), 0);
    std::shuffle(rows.begin(), rows.end(), rng);
    rows.resize(static_cast<std::size_t>(k));
    std::sort(rows.begin(), rows.end());
    p.gamma = p.Gamma * x_star;
    Vec lambda = Vec::Zero(m);
    for (int i = 0; i < m; ++i) p.gamma[i] += uniform(rng, 0.1, 1.0);
    for (int r : rows) {
      p.gamma[r] = p.Gamma.row(r).dot(x_star);
      lambda[r] = uniform(rng, 0.1, 2.0);
    }
    p.h = -p.H * x_star - p.Gamma.transpose() * lambda;

    DualActiveSetQp qp(n, m);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma));
    ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal) << "trial " << trial;
    EXPECT_LE(rel_diff(qp.solution(), x_star), 1e-9) << "trial " << trial;
    EXPECT_LE(rel_diff(qp.multipliers(), lambda), 1e-8) << "trial " << trial;
    const IndexSpan a = qp.active_set();
    EXPECT_EQ(std::vector<int>(a.begin(), a.end()), rows) << "trial " << trial;
    EXPECT_EQ(kkt_failure(p, qp), "") << "trial " << trial;
  }
}

TEST(DualActiveSetQp, ContradictingPairIsInfeasible) {
  Rng rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = uniform_int(rng, 1, 10);
    const Vec a = randn(rng, n, 1);
    const double b = uniform(rng, -2.0, 2.0);
    Qp p;
    p.H = random_spd(rng, n, 10.0);
    p.h = randn(rng, n, 1);
    p.Gamma.resize(2, n);
    p.Gamma << a.transpose(), -a.transpose();  // a'U <= b and -a'U <= -b - 1
    p.gamma.resize(2);
    p.gamma << b, -b - 1.0;
    DualActiveSetQp qp(n, 2);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma));
    EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kInfeasible) << "trial " << trial;
    EXPECT_EQ(qp.status(), QpStatus::kInfeasible);
    // The last iterate is still dual feasible.
    const Vec stationarity = p.H * qp.solution() + p.h + p.Gamma.transpose() * qp.multipliers();
    EXPECT_LE(stationarity.norm(), 1e-9 * std::max(1.0, p.h.norm())) << "trial " << trial;
    EXPECT_GE(qp.multipliers().minCoeff(), 0.0) << "trial " << trial;
  }
}

// A Farkas certificate is planted: one extra row is minus a positive combination of others with
// a bound that the combination cannot reach.
TEST(DualActiveSetQp, RandomInfeasibleSystemsAreReportedInfeasible) {
  Rng rng(11);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = uniform_int(rng, 1, 30);
    const int m = uniform_int(rng, 1, 90);
    Qp p = random_feasible_qp(rng, n, m, std::pow(10.0, uniform(rng, 0.0, 3.0)));
    const int used = uniform_int(rng, 1, std::min(m, n + 3));
    Vec row = Vec::Zero(n);
    double bound = 0.0;
    for (int k = 0; k < used; ++k) {
      const int i = uniform_int(rng, 0, m - 1);
      const double w = uniform(rng, 0.1, 1.0);
      row -= w * p.Gamma.row(i).transpose();
      bound -= w * p.gamma[i];
    }
    bound -= uniform(rng, 0.05, 1.0) * std::max(1.0, std::abs(bound));
    p.Gamma.conservativeResize(m + 1, n);
    p.gamma.conservativeResize(m + 1);
    const int at = uniform_int(rng, 0, m);
    p.Gamma.row(m) = p.Gamma.row(at);
    p.gamma[m] = p.gamma[at];
    p.Gamma.row(at) = row.transpose();
    p.gamma[at] = bound;

    DualActiveSetQp qp(n, m + 1);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma));
    EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kInfeasible) << "trial " << trial;
  }
}

TEST(DualActiveSetQp, ZeroRowWithNegativeBoundIsInfeasible) {
  const Mat H = Mat::Identity(2, 2);
  Mat Gamma(2, 2);
  Gamma << 1, 0, 0, 0;
  DualActiveSetQp qp(2, 2);
  ASSERT_TRUE(qp.setup(H, Gamma));
  EXPECT_EQ(qp.solve(Vec::Ones(2), Vec::Constant(2, 1.0)), QpStatus::kOptimal);
  Vec gamma(2);
  gamma << 1.0, -1.0;
  EXPECT_EQ(qp.solve(Vec::Ones(2), gamma), QpStatus::kInfeasible);
}

TEST(DualActiveSetQp, WarmStartAlongParameterPathMatchesColdWithFewerIterations) {
  const int steps = 10;
  const int n = 3 * steps;
  Rng rng(1);
  DualActiveSetQp cold(n, 4 * n), warm(n, 4 * n);
  int cold_total = 0, warm_total = 0, optimal_warm_starts = 0;
  std::vector<int> previous;
  const int ticks = 300;
  for (int tick = 0; tick < ticks; ++tick) {
    const double t = 0.02 * tick;
    Vec v0(3), v_ref(3);
    v0 << 2.0 * std::sin(t), 1.5 * std::cos(0.7 * t), 0.5 * std::sin(1.3 * t);
    v_ref << 5.0 * std::cos(0.5 * t), 4.0 * std::sin(0.3 * t + 1.0), 3.0;
    const Qp p = mpc_qp(rng, steps, 0.1, v0, v_ref, 2.5, 3.0);
    if (tick == 0) {
      ASSERT_TRUE(cold.setup(p.H, p.Gamma));
      ASSERT_TRUE(warm.setup(p.H, p.Gamma));
    }
    ASSERT_EQ(cold.solve(p.h, p.gamma), QpStatus::kOptimal);
    ASSERT_EQ(
        warm.solve(p.h, p.gamma, IndexSpan{previous.data(), static_cast<int>(previous.size())}),
        QpStatus::kOptimal);
    EXPECT_LE(rel_diff(warm.solution(), cold.solution()), 1e-9) << "tick " << tick;
    EXPECT_LE(rel_diff(warm.objective(), cold.objective()), 1e-9) << "tick " << tick;
    EXPECT_EQ(kkt_failure(p, warm), "") << "tick " << tick;
    cold_total += cold.iterations();
    warm_total += warm.iterations();
    if (tick > 0 && warm.iterations() == 0) ++optimal_warm_starts;
    const IndexSpan a = warm.active_set();
    previous.assign(a.begin(), a.end());
  }
  RecordProperty("cold_iterations", cold_total);
  RecordProperty("warm_iterations", warm_total);
  EXPECT_LT(warm_total, cold_total);
  // Along a slow path the previous active set is usually already optimal: the warm solves
  // need a small fraction of the cold iterations.
  EXPECT_LT(5 * warm_total, cold_total) << "cold " << cold_total << " warm " << warm_total;
  EXPECT_GT(optimal_warm_starts, ticks / 2);
}

TEST(DualActiveSetQp, WarmStartWithOptimalSetNeedsNoIterations) {
  Rng rng(8);
  for (int trial = 0; trial < 50; ++trial) {
    const Qp p = random_feasible_qp(rng, 30, 100, 100.0);
    DualActiveSetQp qp(30, 100), fresh(30, 100);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma));
    ASSERT_TRUE(fresh.setup(p.H, p.Gamma));
    ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
    const std::vector<int> a(qp.active_set().begin(), qp.active_set().end());
    const Vec u = qp.solution();
    const IndexSpan span{a.data(), static_cast<int>(a.size())};
    // Reusing the factorization of the previous solve, and rebuilding it in a fresh solver.
    ASSERT_EQ(qp.solve(p.h, p.gamma, span), QpStatus::kOptimal);
    EXPECT_EQ(qp.iterations(), 0);
    EXPECT_EQ(qp.warm_start_rows(), static_cast<int>(a.size()));
    EXPECT_LE(rel_diff(qp.solution(), u), 1e-12);
    ASSERT_EQ(fresh.solve(p.h, p.gamma, span), QpStatus::kOptimal);
    EXPECT_EQ(fresh.iterations(), 0);
    EXPECT_LE(rel_diff(fresh.solution(), u), 1e-12);
  }
}

TEST(DualActiveSetQp, WarmStartFromGarbageSetReturnsOptimum) {
  Rng rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = uniform_int(rng, 2, 30);
    const int m = uniform_int(rng, std::max(n, 3), 100);
    Qp p = random_feasible_qp(rng, n, m, 100.0);
    // A row dependent on two others, so that a warm set can contain dependent rows.
    p.Gamma.row(m - 1) = 0.5 * p.Gamma.row(0) + 2.0 * p.Gamma.row(1 % m);
    p.gamma[m - 1] = std::max(p.gamma[m - 1], 0.5 * p.gamma[0] + 2.0 * p.gamma[1 % m]) + 1.0;
    DualActiveSetQp cold(n, m), warm(n, m);
    ASSERT_TRUE(cold.setup(p.H, p.Gamma));
    ASSERT_TRUE(warm.setup(p.H, p.Gamma));
    ASSERT_EQ(cold.solve(p.h, p.gamma), QpStatus::kOptimal);

    // A span without data is an empty warm set.
    ASSERT_EQ(warm.solve(p.h, p.gamma, IndexSpan{nullptr, 5}), QpStatus::kOptimal);
    EXPECT_EQ(warm.warm_start_rows(), 0);
    EXPECT_EQ(warm.iterations(), cold.iterations());

    std::vector<int> garbage = {-1, m, m + 7, 0, 0, 1, m - 1, m - 1};
    for (int k = 0; k < n + 5; ++k) garbage.push_back(uniform_int(rng, 0, m - 1));
    for (int pass = 0; pass < 2; ++pass) {
      // The second pass starts from the factorization the first one left behind.
      ASSERT_EQ(
          warm.solve(p.h, p.gamma, IndexSpan{garbage.data(), static_cast<int>(garbage.size())}),
          QpStatus::kOptimal)
          << "trial " << trial;
      EXPECT_LE(warm.warm_start_rows(), n);
      EXPECT_LE(rel_diff(warm.solution(), cold.solution()), 1e-9) << "trial " << trial;
      EXPECT_LE(rel_diff(warm.objective(), cold.objective()), 1e-9) << "trial " << trial;
      EXPECT_EQ(kkt_failure(p, warm), "") << "trial " << trial;
      std::shuffle(garbage.begin(), garbage.end(), rng);
    }
  }
}

TEST(DualActiveSetQp, WarmRowsWithNegativeMultiplierOrDependenceAreDropped) {
  // min 1/2|U|^2 - U_0  s.t.  U_0 <= 5, 2 U_0 <= 10, U_1 <= -1: the optimum is (1, -1) with only
  // row 2 active; forcing row 0 active would need a negative multiplier, and row 1 is row 0 again.
  const Mat H = Mat::Identity(2, 2);
  Mat Gamma(3, 2);
  Gamma << 1, 0, 2, 0, 0, 1;
  Vec gamma(3);
  gamma << 5, 10, -1;
  Vec h(2);
  h << -1, 0;
  DualActiveSetQp qp(2, 3);
  ASSERT_TRUE(qp.setup(H, Gamma));
  const int warm[] = {0, 1, 2};
  ASSERT_EQ(qp.solve(h, gamma, IndexSpan{warm, 3}), QpStatus::kOptimal);
  EXPECT_EQ(qp.warm_start_rows(), 1);
  EXPECT_EQ(qp.iterations(), 0);
  ASSERT_EQ(qp.active_set().size, 1);
  EXPECT_EQ(qp.active_set()[0], 2);
  EXPECT_NEAR(qp.solution()[0], 1.0, 1e-15);
  EXPECT_NEAR(qp.solution()[1], -1.0, 1e-15);
  EXPECT_NEAR(qp.multipliers()[2], 1.0, 1e-15);
}

// Rows that are positive combinations of accepted warm rows would still be dual feasible, so
// only the dependence test keeps them out of the start set.
TEST(DualActiveSetQp, DependentWarmRowsAreSkipped) {
  Rng rng(17);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = uniform_int(rng, 2, 12);
    const int k = uniform_int(rng, 1, n);
    const Mat base = randn(rng, k, n);
    const Vec x_star = randn(rng, n, 1);
    Qp p;
    p.H = random_spd(rng, n, 100.0);
    p.Gamma.resize(2 * k, n);
    p.Gamma.topRows(k) = base;
    for (int i = 0; i < k; ++i) {
      // Row k + i: positive combination of rows 0..i, touching x* as well.
      Vec w = Vec::Zero(k);
      w.head(i + 1) = randn(rng, i + 1, 1).cwiseAbs() + Vec::Constant(i + 1, 0.1);
      p.Gamma.row(k + i) = w.transpose() * base;
    }
    p.gamma = p.Gamma * x_star;
    Vec lambda = Vec::Zero(2 * k);
    for (int i = 0; i < k; ++i) lambda[i] = uniform(rng, 0.5, 1.0);
    p.h = -p.H * x_star - p.Gamma.transpose() * lambda;
    std::vector<int> warm(static_cast<std::size_t>(2 * k));
    std::iota(warm.begin(), warm.end(), 0);
    DualActiveSetQp qp(n, 2 * k);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma));
    ASSERT_EQ(qp.solve(p.h, p.gamma, IndexSpan{warm.data(), 2 * k}), QpStatus::kOptimal);
    EXPECT_EQ(qp.warm_start_rows(), k) << "trial " << trial;
    EXPECT_EQ(qp.active_set().size, k) << "trial " << trial;
    EXPECT_LE(rel_diff(qp.solution(), x_star), 1e-9) << "trial " << trial;
    EXPECT_EQ(kkt_failure(p, qp), "") << "trial " << trial;
  }
}

// Many warm solves on one solver reuse and update one factorization (and rebuild it now and
// then); every answer must still equal a cold solve.
TEST(DualActiveSetQp, LongWarmSequencesStayExact) {
  Rng rng(21);
  const int n = 30, m = 100;
  const Qp base = random_feasible_qp(rng, n, m, 1000.0);
  DualActiveSetQp warm(n, m), cold(n, m);
  ASSERT_TRUE(warm.setup(base.H, base.Gamma));
  ASSERT_TRUE(cold.setup(base.H, base.Gamma));
  std::vector<int> previous;
  double worst = 0.0;
  int changed_sets = 0;
  for (int tick = 0; tick < 2000; ++tick) {
    const Vec h = base.h + 0.3 * randn(rng, n, 1);
    const Vec gamma = base.gamma + 0.05 * randn(rng, m, 1).cwiseAbs();
    ASSERT_EQ(cold.solve(h, gamma), QpStatus::kOptimal);
    ASSERT_EQ(warm.solve(h, gamma, IndexSpan{previous.data(), static_cast<int>(previous.size())}),
              QpStatus::kOptimal);
    worst = std::max(worst, rel_diff(warm.solution(), cold.solution()));
    if (warm.iterations() > 0) ++changed_sets;
    previous.assign(warm.active_set().begin(), warm.active_set().end());
  }
  EXPECT_LE(worst, 1e-10);
  EXPECT_GT(changed_sets, 100);  // the sequence does exercise the add/drop updates
}

TEST(DualActiveSetQp, IterationLimitIsReported) {
  Rng rng(4);
  const Qp p = random_feasible_qp(rng, 20, 60, 10.0);
  DualActiveSetQp full(20, 60);
  ASSERT_TRUE(full.setup(p.H, p.Gamma));
  ASSERT_EQ(full.solve(p.h, p.gamma), QpStatus::kOptimal);
  ASSERT_GT(full.iterations(), 1);
  QpSettings settings;
  settings.max_iterations = 1;
  DualActiveSetQp limited(20, 60, settings);
  ASSERT_TRUE(limited.setup(p.H, p.Gamma));
  EXPECT_EQ(limited.solve(p.h, p.gamma), QpStatus::kIterationLimit);
  EXPECT_EQ(limited.iterations(), 1);
  // The iterate is dual feasible: stationarity with non-negative multipliers.
  const Vec stationarity =
      p.H * limited.solution() + p.h + p.Gamma.transpose() * limited.multipliers();
  EXPECT_LE(stationarity.norm(), 1e-9 * std::max(1.0, p.h.norm()));
  EXPECT_GE(limited.multipliers().minCoeff(), 0.0);
  EXPECT_GT(limited.multipliers().maxCoeff(), 0.0);
  settings.max_iterations = full.iterations();
  DualActiveSetQp exact(20, 60, settings);
  ASSERT_TRUE(exact.setup(p.H, p.Gamma));
  EXPECT_EQ(exact.solve(p.h, p.gamma), QpStatus::kOptimal);
}

TEST(DualActiveSetQp, NonFiniteOrMissizedInputIsRejected) {
  Rng rng(6);
  const Qp p = random_feasible_qp(rng, 5, 12, 10.0);
  DualActiveSetQp qp(5, 12);
  ASSERT_TRUE(qp.setup(p.H, p.Gamma));
  ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
  Vec h = p.h;
  h[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(qp.solve(h, p.gamma), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.status(), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.active_set().size, 0);
  EXPECT_TRUE(qp.solution().isZero(0.0));
  Vec gamma = p.gamma;
  gamma[7] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(qp.solve(p.h, gamma), QpStatus::kInvalidInput);
  gamma[7] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(qp.solve(p.h, gamma), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.solve(p.h.head(4), p.gamma), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.solve(p.h, p.gamma.head(11)), QpStatus::kInvalidInput);
  // The solver recovers on the next valid input.
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
}

TEST(DualActiveSetQp, NonSpdHessianIsRejected) {
  Rng rng(7);
  const Qp p = random_feasible_qp(rng, 6, 10, 10.0);
  DualActiveSetQp qp(6, 10);
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);  // never set up
  ASSERT_TRUE(qp.setup(p.H, p.Gamma));
  Mat indefinite = p.H;
  indefinite(3, 3) = -1.0;
  EXPECT_FALSE(qp.setup(indefinite, p.Gamma));
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);
  EXPECT_EQ(qp.status(), QpStatus::kNotSetUp);
  Mat singular = p.H;
  singular.row(5).setZero();
  singular.col(5).setZero();
  EXPECT_FALSE(qp.setup(singular, p.Gamma));
  Mat nan_gamma = p.Gamma;
  nan_gamma(2, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(qp.setup(p.H, nan_gamma));
  EXPECT_FALSE(qp.setup(p.H, p.Gamma.topRows(9)));
  EXPECT_FALSE(qp.setup(p.H.topLeftCorner(5, 5), p.Gamma));
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);
  ASSERT_TRUE(qp.setup(p.H, p.Gamma));
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
}

TEST(DualActiveSetQp, OnlyTheSymmetricPartOfHMatters) {
  Rng rng(12);
  const Qp p = random_feasible_qp(rng, 8, 20, 10.0);
  const Mat skew = randn(rng, 8, 8);
  DualActiveSetQp sym(8, 20), asym(8, 20);
  ASSERT_TRUE(sym.setup(p.H, p.Gamma));
  ASSERT_TRUE(asym.setup(p.H + 0.1 * (skew - skew.transpose()), p.Gamma));
  ASSERT_EQ(sym.solve(p.h, p.gamma), QpStatus::kOptimal);
  ASSERT_EQ(asym.solve(p.h, p.gamma), QpStatus::kOptimal);
  EXPECT_LE(rel_diff(asym.solution(), sym.solution()), 1e-12);
}

TEST(DualActiveSetQp, SetupAndSolveDoNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  Rng rng(13);
  const int n = 30, m = 100;
  const Qp p = random_feasible_qp(rng, n, m, 100.0);
  std::vector<Vec> hs, gammas;
  for (int k = 0; k < 50; ++k) {
    hs.push_back(p.h + 0.5 * randn(rng, n, 1));
    gammas.push_back(p.gamma + 0.1 * randn(rng, m, 1).cwiseAbs());
  }
  DualActiveSetQp qp(n, m);
  std::vector<int> warm(static_cast<std::size_t>(n) + 5, 0);
  int statuses_ok = 0;
  epc::test::AllocationCounter counter;
  statuses_ok += qp.setup(p.H, p.Gamma);
  for (int k = 0; k < 50; ++k) {
    statuses_ok += qp.solve(hs[k], gammas[k]) == QpStatus::kOptimal;
    // Warm start from the active set just found (copied into preallocated storage), plus junk.
    const IndexSpan a = qp.active_set();
    int w = 0;
    for (int i = 0; i < a.size; ++i) warm[static_cast<std::size_t>(w++)] = a[i];
    warm[static_cast<std::size_t>(w++)] = -3;
    warm[static_cast<std::size_t>(w++)] = k % m;
    statuses_ok += qp.solve(hs[(k + 1) % 50], gammas[(k + 1) % 50], IndexSpan{warm.data(), w}) ==
                   QpStatus::kOptimal;
  }
  statuses_ok += qp.solve(hs[0], gammas[0]) != QpStatus::kInfeasible;
  const std::size_t allocations = counter.stop();
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(statuses_ok, 102);
}

// Degenerate vertex: x* with n independent active rows, every row duplicated (some scaled) and
// extra rows through x* with zero multiplier, so more rows touch x* than there are variables.
TEST(DualActiveSetQp, DegenerateProblemGivesIndependentSetAndOptimum) {
  Rng rng(14);
  for (int trial = 0; trial < 100; ++trial) {
    const int n = uniform_int(rng, 2, 20);
    const int extra = uniform_int(rng, 1, 2 * n);
    const int m = 2 * n + extra + 5;
    Qp p;
    p.H = random_spd(rng, n, 100.0);
    const Vec x_star = randn(rng, n, 1);
    const Mat base = randn(rng, n, n);
    p.Gamma.resize(m, n);
    p.gamma.resize(m);
    Vec lambda = Vec::Zero(m);
    int row = 0;
    for (int i = 0; i < n; ++i) {
      const double scale = (i % 3 == 0) ? 2.0 : 1.0;
      p.Gamma.row(row) = base.row(i);
      p.Gamma.row(row + 1) = scale * base.row(i);
      lambda[row] = uniform(rng, 0.1, 1.0);
      row += 2;
    }
    for (int i = 0; i < extra + 5; ++i) {
      // Convex combinations of the active normals touch x* without changing the optimum; the
      // last five are strictly inactive random rows.
      Vec w = randn(rng, n, 1).cwiseAbs();
      p.Gamma.row(row++) =
          i < extra ? Vec(base.transpose() * w).transpose() : Vec(randn(rng, n, 1)).transpose();
    }
    p.gamma = p.Gamma * x_star;
    for (int i = 2 * n + extra; i < m; ++i) p.gamma[i] += 1.0;
    p.h = -p.H * x_star - p.Gamma.transpose() * lambda;
    std::vector<int> perm(static_cast<std::size_t>(m));
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    Qp shuffled = p;
    for (int i = 0; i < m; ++i) {
      shuffled.Gamma.row(i) = p.Gamma.row(perm[static_cast<std::size_t>(i)]);
      shuffled.gamma[i] = p.gamma[perm[static_cast<std::size_t>(i)]];
    }

    DualActiveSetQp qp(n, m);
    ASSERT_TRUE(qp.setup(shuffled.H, shuffled.Gamma));
    ASSERT_EQ(qp.solve(shuffled.h, shuffled.gamma), QpStatus::kOptimal) << "trial " << trial;
    EXPECT_LE(rel_diff(qp.solution(), x_star), 1e-9) << "trial " << trial;
    EXPECT_LE(qp.active_set().size, n);
    EXPECT_EQ(kkt_failure(shuffled, qp), "") << "trial " << trial;
    // Warm start from every row: dependent ones must be skipped.
    std::vector<int> all(static_cast<std::size_t>(m));
    std::iota(all.begin(), all.end(), 0);
    std::shuffle(all.begin(), all.end(), rng);
    ASSERT_EQ(qp.solve(shuffled.h, shuffled.gamma, IndexSpan{all.data(), m}), QpStatus::kOptimal);
    EXPECT_LE(rel_diff(qp.solution(), x_star), 1e-9) << "trial " << trial;
    EXPECT_EQ(kkt_failure(shuffled, qp), "") << "trial " << trial;
  }
}

TEST(DualActiveSetQp, NoRowsGiveTheUnconstrainedMinimum) {
  Rng rng(15);
  const Mat H = random_spd(rng, 7, 50.0);
  const Vec h = randn(rng, 7, 1);
  DualActiveSetQp qp(7, 0);
  ASSERT_TRUE(qp.setup(H, Mat(0, 7)));
  ASSERT_EQ(qp.solve(h, Vec(0)), QpStatus::kOptimal);
  const Vec expected = -H.llt().solve(h);
  EXPECT_LE(rel_diff(qp.solution(), expected), 1e-12);
  EXPECT_EQ(qp.iterations(), 0);
  EXPECT_EQ(qp.active_set().size, 0);
}

TEST(DualActiveSetQp, BadlyScaledRowsMatchIpopt) {
  Rng rng(16);
  Agreement agreement;
  for (int trial = 0; trial < 30; ++trial) {
    Qp p = random_feasible_qp(rng, 10, 40, 100.0);
    for (int i = 0; i < 40; ++i) {
      const double s = std::pow(10.0, uniform(rng, -3.0, 3.0));
      p.Gamma.row(i) *= s;
      p.gamma[i] *= s;
    }
    expect_matches_ipopt(p, agreement, "scaled trial " + std::to_string(trial));
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(agreement.solved, 30);
  RecordProperty("worst_objective_rel", sci(agreement.worst_objective));
  RecordProperty("worst_solution_rel", sci(agreement.worst_solution));
}

}  // namespace
}  // namespace epc
