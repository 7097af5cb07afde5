// Tests of the soft-constrained QP (report eq. 2.36-2.37): against Ipopt on the augmented
// problem written out independently here, limits in the penalty, infeasible state rows,
// multiplier/slack relation, warm start, rejection of bad data and allocation.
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
#include "epc/qp/soft_qp.hpp"
#include "support/alloc_counter.hpp"
#include "support/problems.hpp"

namespace epc {
namespace {

using Rng = std::mt19937;

using test::randn;
using test::random_spd;
using test::uniform;
using test::uniform_int;

double rel_diff(double a, double b) {
  return std::abs(a - b) / std::max(1.0, std::abs(b));
}
double rel_diff(const Vec& a, const Vec& b) {
  return (a - b).norm() / std::max(1.0, b.norm());
}

IndexSpan span(const std::vector<int>& v) {
  return IndexSpan{v.data(), static_cast<int>(v.size())};
}

struct SoftProblem {
  Mat H;
  Vec h;
  Mat Gamma;
  Vec gamma;
  std::vector<int> soft_rows;
  Vec weight;
};

// Hard rows are feasible around x0; soft rows get bounds that contradict each other and the hard
// rows, so that most solutions need slack.
SoftProblem random_soft_problem(Rng& rng, int n, int m, int n_soft) {
  SoftProblem p;
  p.H = random_spd(rng, n, std::pow(10.0, uniform(rng, 0.0, 3.0)));
  p.Gamma = randn(rng, m, n);
  const Vec x0 = randn(rng, n, 1);
  p.gamma = p.Gamma * x0;
  std::vector<int> rows(static_cast<std::size_t>(m));
  std::iota(rows.begin(), rows.end(), 0);
  std::shuffle(rows.begin(), rows.end(), rng);
  p.soft_rows.assign(rows.begin(), rows.begin() + n_soft);
  std::vector<bool> soft(static_cast<std::size_t>(m), false);
  for (int r : p.soft_rows) soft[static_cast<std::size_t>(r)] = true;
  for (int i = 0; i < m; ++i)
    p.gamma[i] +=
        soft[static_cast<std::size_t>(i)] ? uniform(rng, -2.0, 0.5) : uniform(rng, 0.1, 1.0);
  p.weight.resize(n_soft);
  for (int j = 0; j < n_soft; ++j) p.weight[j] = std::pow(10.0, uniform(rng, -1.0, 3.0));
  p.h = -p.H * (x0 + 3.0 * randn(rng, n, 1));
  return p;
}

// The augmented problem of eq. 2.37 over [U; eps], written out independently of the solver.
void augmented(const SoftProblem& p, Mat& H_aug, Vec& h_aug, Mat& Gamma_aug) {
  const Index n = p.H.rows(), m = p.Gamma.rows(), s = p.weight.size();
  H_aug = Mat::Zero(n + s, n + s);
  H_aug.topLeftCorner(n, n) = p.H;
  H_aug.bottomRightCorner(s, s) = p.weight.asDiagonal();
  h_aug = Vec::Zero(n + s);
  h_aug.head(n) = p.h;
  Gamma_aug = Mat::Zero(m, n + s);
  Gamma_aug.leftCols(n) = p.Gamma;
  for (Index j = 0; j < s; ++j) Gamma_aug(p.soft_rows[static_cast<std::size_t>(j)], n + j) = -1.0;
}

TEST(SoftQp, MatchesIpoptOnAugmentedProblem) {
  Rng rng(31);
  double worst = 0.0;
  for (int trial = 0; trial < test::trials(200); ++trial) {
    const int n = trial % 10 == 9 ? uniform_int(rng, 20, 30) : uniform_int(rng, 1, 12);
    const int m = uniform_int(rng, 1, 3 * n + 6);
    const int n_soft = uniform_int(rng, 0, m);
    const SoftProblem p = random_soft_problem(rng, n, m, n_soft);
    SoftConstrainedQp qp(n, m, n_soft);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
    ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal) << "trial " << trial;

    Mat H_aug, Gamma_aug;
    Vec h_aug;
    augmented(p, H_aug, h_aug, Gamma_aug);
    const compiler::IpoptQpResult ref = compiler::solve_qp_ipopt(H_aug, h_aug, Gamma_aug, p.gamma);
    ASSERT_TRUE(ref.converged) << "trial " << trial << ": " << ref.message;
    Vec ours(n + n_soft);
    ours << qp.solution(), qp.slack();
    EXPECT_LE(rel_diff(ours, ref.u), 1e-7) << "trial " << trial;
    EXPECT_LE(rel_diff(qp.objective(), ref.objective), 1e-7) << "trial " << trial;
    worst = std::max(worst, rel_diff(ours, ref.u));

    // Stationarity and feasibility of the augmented problem, without any reference.
    const Vec& lambda = qp.multipliers();
    const Vec stat = H_aug * ours + h_aug + Gamma_aug.transpose() * lambda;
    EXPECT_LE(stat.lpNorm<Eigen::Infinity>(),
              1e-9 * std::max({1.0, H_aug.norm() * ours.norm(), h_aug.norm()}))
        << "trial " << trial;
    EXPECT_LE((Gamma_aug * ours - p.gamma).maxCoeff(),
              1e-9 * std::max(1.0, p.gamma.lpNorm<Eigen::Infinity>()));
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", worst);
  RecordProperty("worst_solution_rel", buf);
}

TEST(SoftQp, LargePenaltyApproachesHardSolution) {
  Rng rng(32);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = uniform_int(rng, 2, 15), m = uniform_int(rng, n, 4 * n);
    SoftProblem p = random_soft_problem(rng, n, m, m / 2);
    // Make the soft rows satisfiable too: the hard problem is feasible at x0 then.
    const Vec x0 = randn(rng, n, 1);
    p.gamma = p.Gamma * x0 + Vec::Constant(m, 0.2);
    DualActiveSetQp hard(n, m);
    ASSERT_TRUE(hard.setup(p.H, p.Gamma));
    ASSERT_EQ(hard.solve(p.h, p.gamma), QpStatus::kOptimal);
    double previous = std::numeric_limits<double>::infinity();
    for (double w : {1e0, 1e2, 1e4, 1e6, 1e8}) {
      SoftConstrainedQp soft(n, m, m / 2);
      ASSERT_TRUE(soft.setup(p.H, p.Gamma, span(p.soft_rows), Vec::Constant(m / 2, w)));
      ASSERT_EQ(soft.solve(p.h, p.gamma), QpStatus::kOptimal);
      const double d = rel_diff(Vec(soft.solution()), hard.solution());
      EXPECT_LE(d, previous + 1e-12) << "trial " << trial << " weight " << w;
      previous = d;
    }
    EXPECT_LE(previous, 1e-5) << "trial " << trial;
  }
}

// MPC shape: velocity rows soft, input rows hard, initial velocity beyond the velocity bound so
// that no admissible input brings the first steps back inside: the hard QP is infeasible.
TEST(SoftQp, InfeasibleStateRowsStillGiveOptimalWithPositiveSlack) {
  const int steps = 10, n = 3 * steps;
  const double dt = 0.1, u_max = 1.0, v_max = 2.0;
  Mat t = Mat::Zero(n, n);
  for (int i = 0; i < steps; ++i)
    for (int j = 0; j <= i; ++j) t.block(3 * i, 3 * j, 3, 3) = dt * Mat::Identity(3, 3);
  const Mat H = 10.0 * t.transpose() * t + 0.1 * Mat::Identity(n, n);
  Mat Gamma(4 * n, n);
  Gamma << Mat::Identity(n, n), -Mat::Identity(n, n), t, -t;
  std::vector<int> soft_rows(static_cast<std::size_t>(2 * n));
  std::iota(soft_rows.begin(), soft_rows.end(), 2 * n);
  const Vec weight = Vec::Constant(2 * n, 1e3);
  Rng rng(33);
  for (int trial = 0; trial < 20; ++trial) {
    Vec v0(3);
    v0 << 2.0 * v_max + uniform(rng, 0.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0);
    Vec v0_rep(n);
    for (int i = 0; i < steps; ++i) v0_rep.segment(3 * i, 3) = v0;
    const Vec h = -10.0 * t.transpose() * (Vec::Zero(n) - v0_rep);
    Vec gamma(4 * n);
    gamma << Vec::Constant(n, u_max), Vec::Constant(n, u_max), Vec::Constant(n, v_max) - v0_rep,
        Vec::Constant(n, v_max) + v0_rep;

    DualActiveSetQp hard(n, 4 * n);
    ASSERT_TRUE(hard.setup(H, Gamma));
    EXPECT_EQ(hard.solve(h, gamma), QpStatus::kInfeasible);

    SoftConstrainedQp soft(n, 4 * n, 2 * n);
    ASSERT_TRUE(soft.setup(H, Gamma, span(soft_rows), weight));
    ASSERT_EQ(soft.solve(h, gamma), QpStatus::kOptimal);
    EXPECT_GT(soft.slack().maxCoeff(), 0.1);
    EXPECT_GE(soft.slack().minCoeff(), -1e-12);
    const Vec u = soft.solution();
    EXPECT_LE(u.lpNorm<Eigen::Infinity>(), u_max + 1e-9);  // hard input rows hold
    // Braking as hard as allowed is the best the inputs can do against the x-velocity excess.
    for (int i = 0; i < steps; ++i) EXPECT_NEAR(u[3 * i], -u_max, 1e-9);
  }
}

TEST(SoftQp, SlackIsMultiplierOverWeight) {
  Rng rng(34);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = uniform_int(rng, 1, 10), m = uniform_int(rng, 1, 30);
    const int n_soft = uniform_int(rng, 0, m);
    const SoftProblem p = random_soft_problem(rng, n, m, n_soft);
    SoftConstrainedQp qp(n, m, n_soft);
    ASSERT_TRUE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
    ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
    for (int j = 0; j < n_soft; ++j) {
      const double expected =
          qp.multipliers()[p.soft_rows[static_cast<std::size_t>(j)]] / p.weight[j];
      EXPECT_NEAR(qp.slack()[j], expected, 1e-9 * std::max(1.0, std::abs(expected)))
          << "trial " << trial;
    }
  }
}

TEST(SoftQp, WarmStartUsesGammaRowNumbering) {
  Rng rng(35);
  const SoftProblem p = random_soft_problem(rng, 12, 40, 20);
  SoftConstrainedQp qp(12, 40, 20);
  ASSERT_TRUE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
  ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
  ASSERT_GT(qp.iterations(), 0);
  const std::vector<int> active(qp.active_set().begin(), qp.active_set().end());
  for (int r : active) EXPECT_LT(r, 40);
  const Vec u = qp.solution();
  SoftConstrainedQp fresh(12, 40, 20);
  ASSERT_TRUE(fresh.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
  ASSERT_EQ(fresh.solve(p.h, p.gamma, span(active)), QpStatus::kOptimal);
  EXPECT_EQ(fresh.iterations(), 0);
  EXPECT_EQ(fresh.warm_start_rows(), static_cast<int>(active.size()));
  EXPECT_LE(rel_diff(Vec(fresh.solution()), u), 1e-12);
}

TEST(SoftQp, SetupRejectsBadData) {
  Rng rng(36);
  const SoftProblem p = random_soft_problem(rng, 4, 8, 3);
  SoftConstrainedQp qp(4, 8, 3);
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);
  ASSERT_TRUE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
  ASSERT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);

  std::vector<int> repeated = p.soft_rows;
  repeated[2] = repeated[0];
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(repeated), p.weight));
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);
  EXPECT_EQ(qp.status(), QpStatus::kNotSetUp);
  std::vector<int> out_of_range = p.soft_rows;
  out_of_range[1] = 8;
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(out_of_range), p.weight));
  std::vector<int> too_few(p.soft_rows.begin(), p.soft_rows.begin() + 2);
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(too_few), p.weight));
  Vec zero_weight = p.weight;
  zero_weight[1] = 0.0;
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(p.soft_rows), zero_weight));
  Vec nan_weight = p.weight;
  nan_weight[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(p.soft_rows), nan_weight));
  EXPECT_FALSE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight.head(2)));
  Mat indefinite = p.H;
  indefinite(0, 0) = -1.0;
  EXPECT_FALSE(qp.setup(indefinite, p.Gamma, span(p.soft_rows), p.weight));
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kNotSetUp);

  ASSERT_TRUE(qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight));
  Vec h = p.h;
  h[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(qp.solve(h, p.gamma), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.solve(p.h.head(3), p.gamma), QpStatus::kInvalidInput);
  EXPECT_EQ(qp.solve(p.h, p.gamma), QpStatus::kOptimal);
}

TEST(SoftQp, SetupAndSolveDoNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  Rng rng(37);
  const int n = 30, m = 100, n_soft = 50;
  const SoftProblem p = random_soft_problem(rng, n, m, n_soft);
  std::vector<Vec> hs;
  for (int k = 0; k < 20; ++k) hs.push_back(p.h + 0.5 * randn(rng, n, 1));
  SoftConstrainedQp qp(n, m, n_soft);
  std::vector<int> warm(static_cast<std::size_t>(n + n_soft), 0);
  int ok = 0;
  epc::test::AllocationCounter counter;
  ok += qp.setup(p.H, p.Gamma, span(p.soft_rows), p.weight);
  for (int k = 0; k < 20; ++k) {
    ok += qp.solve(hs[static_cast<std::size_t>(k)], p.gamma) == QpStatus::kOptimal;
    const IndexSpan a = qp.active_set();
    std::copy(a.begin(), a.end(), warm.begin());
    ok += qp.solve(hs[static_cast<std::size_t>((k + 1) % 20)], p.gamma,
                   IndexSpan{warm.data(), a.size}) == QpStatus::kOptimal;
  }
  const std::size_t allocations = counter.stop();
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(ok, 41);
}

}  // namespace
}  // namespace epc
