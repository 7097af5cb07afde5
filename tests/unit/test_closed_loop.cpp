// The outer-loop closed loop under the exact MPC: constraint satisfaction on the model
// the MPC predicts with, tracking where the constraints allow it, and the reference
// trajectories' derivatives.
#include <gtest/gtest.h>

#include <random>

#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/control/outer_loop_parameters.hpp"
#include "support/alloc_counter.hpp"

namespace epc::compiler {
namespace {

MpcProblem benchmark_problem(int N) {
  const VehicleConfig v = load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  const ProblemConfig c =
      load_problem_config(EPC_SOURCE_DIR "/datasets/problems/benchmark_double_integrator.yaml");
  return build_problem(c, v.params, N);
}

// The runtime's outer-loop former against its definition written out per entry (eq.
// 2.25-2.30 in deviation coordinates), on a polynomial reference with analytic derivatives and
// random states and times: r from the sample one step ahead, uref from the step's own, c = A x
// - x, gx from the state box row by row; with feedforward off uref is zero and the rest equal.
TEST(OuterLoopParameters, EqualTheDeviationDefinitionAndAllocateNothing) {
  const ProjectConfig cfg = load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  const MpcProblem p = build_problem(cfg.problem, cfg.vehicle.params);
  auto sample = [](double t) {
    TranslationalReference r;
    r.p = Vec3(0.3 * t * t * t - t, std::sin(2 * t), 1 + 0.5 * t * t);
    r.v = Vec3(0.9 * t * t - 1, 2 * std::cos(2 * t), t);
    r.a = Vec3(1.8 * t, -4 * std::sin(2 * t), 1.0);
    return r;
  };
  std::mt19937_64 rng(2025);
  std::uniform_real_distribution<double> U(-3, 3);
  MpcParameters th = MpcParameters::nominal(p), off = MpcParameters::nominal(p);
  for (int trial = 0; trial < 200; ++trial) {
    Vec x(6);
    for (int i = 0; i < 6; ++i) x(i) = U(rng);
    const double t = 5 + U(rng);
    {
      test::AllocationCounter count;
      outer_loop_parameters(p, x, t, sample, true, th);
      outer_loop_parameters(p, x, t, sample, false, off);
      if (test::allocation_counter_available()) {
        EXPECT_EQ(count.stop(), 0u);
      }
    }
    for (int k = 0; k < p.N; ++k) {
      const TranslationalReference next = sample(t + (k + 1) * p.dt), now = sample(t + k * p.dt);
      for (int i = 0; i < 3; ++i) {
        EXPECT_DOUBLE_EQ(th.r(6 * k + i), next.p(i) - x(i));
        EXPECT_DOUBLE_EQ(th.r(6 * k + 3 + i), next.v(i) - x(3 + i));
        EXPECT_DOUBLE_EQ(th.uref(3 * k + i), now.a(i));
        EXPECT_EQ(off.uref(3 * k + i), 0.0);
      }
    }
    EXPECT_LT((th.c - (p.A * x - x)).cwiseAbs().maxCoeff(), 1e-12);
    // The state rows about x: Gx_k x_{k+1} <= gx_k becomes Gx_k xbar <= gx_k - Gx_k x, row
    // by row.
    Index o = 0;
    for (int k = 0; k < p.N; ++k)
      for (Index i = 0; i < p.Gx[k].rows(); ++i, ++o) {
        double row = p.gx[k](i);
        for (int j = 0; j < 6; ++j) row -= p.Gx[k](i, j) * x(j);
        EXPECT_NEAR(th.gx(o), row, 1e-12) << k << " " << i;
      }
    EXPECT_EQ(o, th.gx.size());
    EXPECT_EQ(off.r, th.r);
    EXPECT_EQ(off.gx, th.gx);
  }
  // The compiler's trajectory form is the same former.
  const CircleTrajectory circle(2.0, 2.0, 1.0, 40.0);
  Vec x(6);
  x << 1.5, 0.2, 0.9, 0.1, -0.3, 0.0;
  MpcParameters a = MpcParameters::nominal(p), b = MpcParameters::nominal(p);
  compiler::outer_loop_parameters(p, x, circle, 3.0, a);
  outer_loop_parameters(
      p, x, 3.0,
      [&circle](double w) {
        const ReferenceSample s = circle.sample(w);
        TranslationalReference r;
        r.p = s.p;
        r.v = s.v;
        r.a = s.a;
        return r;
      },
      true, b);
  EXPECT_EQ(a.r, b.r);
  EXPECT_EQ(a.uref, b.uref);
  EXPECT_EQ(a.c, b.c);
  EXPECT_EQ(a.gx, b.gx);
}

TEST(ClosedLoop, VelocityBoundHoldsOnTheCircleAndLine) {
  for (int N : {10, 20}) {
    const MpcProblem p = benchmark_problem(N);
    ClosedLoopOptions opt;
    opt.steps = 2000;
    // Circle at 2 m/s: the reference exceeds the 1.65 m/s bound, the vehicle must not.
    const CircleTrajectory circle(2.0, 2.0, 1.0, 40.0);
    Vec x0(6);
    x0 << 2, 0, 1, 0, 0, 0;
    const ClosedLoopResult rc = run_outer_loop_mpc(p, circle, x0, opt);
    EXPECT_EQ(rc.failures, 0);
    EXPECT_LE(rc.max_abs_velocity(0), 1.65 + 1e-9);
    EXPECT_LE(rc.max_abs_velocity(1), 1.65 + 1e-9);
    EXPECT_GT(rc.max_abs_velocity(0), 1.6) << "the bound should be reached";
    EXPECT_LE(rc.max_abs_command.maxCoeff(), 5.0 + 1e-9);
    // The line peaks at 7.3 m/s reference speed; the input bound is hit too.
    const BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 40.0);
    x0 << 0, 0, 1, 0, 0, 0;
    const ClosedLoopResult rl = run_outer_loop_mpc(p, line, x0, opt);
    EXPECT_EQ(rl.failures, 0);
    EXPECT_LE(rl.max_abs_velocity(0), 1.65 + 1e-9);
    EXPECT_LE(rl.max_abs_command.maxCoeff(), 5.0 + 1e-9);
    EXPECT_NEAR(rl.max_abs_command(0), 5.0, 1e-9) << "the input bound should be active";
  }
}

TEST(ClosedLoop, TracksAFeasibleReferenceClosely) {
  // 1 m/s circle: every bound inactive once converged; the tracking error must be small.
  const MpcProblem p = benchmark_problem(20);
  const CircleTrajectory circle(2.0, 1.0, 1.0, 40.0);
  Vec x0(6);
  x0 << 2, 0, 1, 0, 1.0, 0;  // on the reference, with its velocity
  ClosedLoopOptions opt;
  opt.steps = 1000;
  const ClosedLoopResult r = run_outer_loop_mpc(p, circle, x0, opt);
  EXPECT_EQ(r.failures, 0);
  EXPECT_LT(r.tracking_mae.maxCoeff(), 2e-3);
}

TEST(ClosedLoop, WarmStartChangesIterationsNotTheAnswer) {
  const MpcProblem p = benchmark_problem(10);
  const BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 10.0);
  Vec x0 = Vec::Zero(6);
  x0(2) = 1;
  ClosedLoopOptions warm, cold;
  warm.steps = cold.steps = 500;
  cold.warm_start = false;
  const ClosedLoopResult a = run_outer_loop_mpc(p, line, x0, warm);
  const ClosedLoopResult b = run_outer_loop_mpc(p, line, x0, cold);
  long ia = 0, ib = 0;
  for (std::size_t k = 0; k < a.commands.size(); ++k) {
    EXPECT_LT((a.commands[k] - b.commands[k]).norm(), 1e-9) << "tick " << k;
    ia += a.iterations[k];
    ib += b.iterations[k];
  }
  EXPECT_LT(ia, ib / 2) << "warm " << ia << " cold " << ib;
}

TEST(Trajectory, DerivativesMatchFiniteDifferences) {
  const CircleTrajectory circle(1.5, 2.5, 1.0, 10.0, 0.3, -0.2);
  const BackAndForthLine line(Vec3(0.5, 0, 1), Vec3(4, -1, 0.5), 1.3, 10.0);
  const Trajectory* trajs[] = {&circle, &line};
  const double e = 1e-5;
  for (const Trajectory* tr : trajs) {
    for (double t = 0.05; t < 5.0; t += 0.173) {
      const ReferenceSample a = tr->sample(t - e), b = tr->sample(t + e), c = tr->sample(t);
      const double tol = 1e-5 * (1 + c.s.norm());
      EXPECT_LT(((b.p - a.p) / (2 * e) - c.v).norm(), tol) << t;
      EXPECT_LT(((b.v - a.v) / (2 * e) - c.a).norm(), tol) << t;
      EXPECT_LT(((b.a - a.a) / (2 * e) - c.j).norm(), tol) << t;
      EXPECT_LT(((b.j - a.j) / (2 * e) - c.s).norm(), tol * 10) << t;
    }
  }
}

TEST(Trajectory, RestToRestMeetsItsBoundaryConditions) {
  double s0[5], s1[5];
  rest_to_rest_7(0.0, s0);
  rest_to_rest_7(1.0, s1);
  EXPECT_DOUBLE_EQ(s0[0], 0.0);
  EXPECT_NEAR(s1[0], 1.0, 1e-12);
  for (int d = 1; d <= 3; ++d) {
    EXPECT_NEAR(s0[d], 0.0, 1e-12);
    EXPECT_NEAR(s1[d], 0.0, 1e-9);
  }
  const BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 10.0);
  EXPECT_NEAR(line.sample(1.2).p(0), 4.0, 1e-12);
  EXPECT_NEAR(line.sample(2.4).p(0), 0.0, 1e-12);
  // Peak speed of the profile: 35/16 L / T.
  EXPECT_NEAR(line.sample(0.6).v(0), 35.0 / 16.0 * 4.0 / 1.2, 1e-9);
}

TEST(Quantile, InterpolatesOrderStatistics) {
  EXPECT_DOUBLE_EQ(quantile({3, 1, 2}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(quantile({1, 2, 3, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile({5, 1}, 1.0), 5.0);
  EXPECT_DOUBLE_EQ(quantile({5, 1}, 0.0), 1.0);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

}  // namespace
}  // namespace epc::compiler
