// Sanity of the Ipopt reference QP solver on problems solved by hand.
#include <gtest/gtest.h>

#include <limits>

#include "epc/compiler/ipopt_qp.hpp"

namespace epc::compiler {
namespace {

// min 1/2 (x1^2 + x2^2) - 2 x1 - 2 x2  s.t.  x1 + x2 <= 1,  x1 - x2 <= 5.
// The unconstrained minimum (2, 2) violates the first row; on x1 + x2 = 1 the minimum is
// (1/2, 1/2), where x + h + lambda (1, 1) = 0 gives lambda = 3/2. Objective 1/4 - 2 = -7/4.
TEST(IpoptQp, TwoDimensionalAnalyticSolution) {
  const Mat H = Mat::Identity(2, 2);
  Vec h(2);
  h << -2, -2;
  Mat Gamma(2, 2);
  Gamma << 1, 1, 1, -1;
  Vec gamma(2);
  gamma << 1, 5;
  const IpoptQpResult r = solve_qp_ipopt(H, h, Gamma, gamma);
  ASSERT_TRUE(r.converged) << r.message;
  EXPECT_NEAR(r.u[0], 0.5, 1e-9);
  EXPECT_NEAR(r.u[1], 0.5, 1e-9);
  EXPECT_NEAR(r.lambda[0], 1.5, 1e-8);
  EXPECT_NEAR(r.lambda[1], 0.0, 1e-8);
  EXPECT_NEAR(r.objective, -1.75, 1e-9);
  EXPECT_GT(r.iterations, 0);
}

// Anisotropic H and a row that is not tight: min 1/2 (4 x1^2 + x2^2) + x1 - x2  s.t. x2 <= 3
// has the unconstrained minimum (-1/4, 1), objective -1/8 - 1/2 = -5/8.
TEST(IpoptQp, InactiveRowGivesUnconstrainedMinimum) {
  Mat H(2, 2);
  H << 4, 0, 0, 1;
  Vec h(2);
  h << 1, -1;
  Mat Gamma(1, 2);
  Gamma << 0, 1;
  Vec gamma(1);
  gamma << 3;
  const IpoptQpResult r = solve_qp_ipopt(H, h, Gamma, gamma);
  ASSERT_TRUE(r.converged) << r.message;
  EXPECT_NEAR(r.u[0], -0.25, 1e-9);
  EXPECT_NEAR(r.u[1], 1.0, 1e-9);
  EXPECT_NEAR(r.lambda[0], 0.0, 1e-8);
  EXPECT_NEAR(r.objective, -0.625, 1e-9);
}

TEST(IpoptQp, InfeasibleProblemDoesNotConverge) {
  const Mat H = Mat::Identity(2, 2);
  const Vec h = Vec::Zero(2);
  Mat Gamma(2, 2);
  Gamma << 1, 0, -1, 0;  // x1 <= 0 and x1 >= 1
  Vec gamma(2);
  gamma << 0, -1;
  const IpoptQpResult r = solve_qp_ipopt(H, h, Gamma, gamma);
  EXPECT_FALSE(r.converged);
  EXPECT_FALSE(r.message.empty());
}

TEST(IpoptQp, BadDataIsReportedNotSolved) {
  const Mat H = Mat::Identity(2, 2);
  const Vec h = Vec::Zero(2);
  const Mat Gamma = Mat::Identity(2, 2);
  const Vec gamma = Vec::Ones(2);
  IpoptQpResult r = solve_qp_ipopt(H, Vec::Zero(3), Gamma, gamma);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.message, "size mismatch");
  r = solve_qp_ipopt(H, h, Gamma, Vec::Ones(3));
  EXPECT_FALSE(r.converged);
  Vec bad = gamma;
  bad[1] = std::numeric_limits<double>::quiet_NaN();
  r = solve_qp_ipopt(H, h, Gamma, bad);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.message, "non-finite data");
}

}  // namespace
}  // namespace epc::compiler
