// Anticipation in growth (LearningOptions::anticipation_steps, perturbations;
// epc/control/parameter_prediction.hpp):
//   - the predicted parameters are the former's own at the predicted state and time, exactly,
//     for a reference linear in time (where the linear continuation past the horizon is exact),
//     for whole and fractional steps; a perturbation is the former at the moved estimate;
//   - growth with anticipation answers with the exact MPC's command on every database tick
//     (1e-9), misses fewer ticks than Alg. 1 alone on the same flights, and grows the same
//     database twice;
//   - bad options are refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "epc/control/outer_loop_parameters.hpp"
#include "epc/control/parameter_prediction.hpp"
#include "epc/db/builder.hpp"
#include "epc/db/learning.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {
namespace {

DatabaseData outer_data() {
  const OuterLoopModel model;
  const DiscreteAffineModel d = discretize(model, Vec::Zero(6), model.hover_input(), 0.1);
  DatabaseData data;
  data.name = "outer";
  data.model = "outer_loop";
  data.problem = MpcProblem::create(d.A, d.B, 8, 0.1);
  Vec q(6);
  q << 10, 10, 10, 1, 1, 1;
  data.problem.set_weights(q.asDiagonal().toDenseMatrix(), 0.1 * Mat::Identity(3, 3));
  for (int i = 0; i < 3; ++i) data.problem.add_input_box(i, -4.0, 4.0);
  for (int i = 3; i < 5; ++i) data.problem.add_state_box(i, -1.5, 1.5);
  data.fallback.horizon = 4;
  return data;
}

double max_diff(const MpcParameters& a, const MpcParameters& b) {
  double d = 0.0;
  d = std::max(d, (a.r - b.r).cwiseAbs().maxCoeff());
  d = std::max(d, (a.c - b.c).cwiseAbs().maxCoeff());
  d = std::max(d, (a.uref - b.uref).cwiseAbs().maxCoeff());
  d = std::max(d, (a.gx - b.gx).cwiseAbs().maxCoeff());
  d = std::max(d, (a.gu - b.gu).cwiseAbs().maxCoeff());
  return d;
}

TEST(ParameterPrediction, IsTheFormerAtThePredictedStateAndTime) {
  const DatabaseData data = outer_data();
  const MpcProblem& p = data.problem;
  // A reference linear in time with a constant acceleration feedforward: the former's samples
  // continue linearly, so the prediction's continuation past the horizon is exact.
  const Vec3 p0(0.3, -1.0, 2.0), v(2.0, 1.0, -0.5), a(0.7, -0.2, 0.1);
  auto sample = [&](double t) {
    TranslationalReference r;
    r.p = p0 + v * t;
    r.v = v;
    r.a = a;
    return r;
  };
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  MpcParameters now = MpcParameters::nominal(p), next = now, expected = now;
  Vec x(6), x1(6), u0(3);
  for (int trial = 0; trial < 50; ++trial) {
    for (int i = 0; i < 6; ++i) x(i) = normal(rng);
    for (int i = 0; i < 3; ++i) u0(i) = 3.0 * normal(rng);
    const double t = 0.37 * trial;
    outer_loop_parameters(p, x, t, sample, true, now);
    for (const double f : {1.0, 0.5, 0.2}) {
      predict_next_parameters(p, now, u0, f, x1, next);
      // The model's step from x under u0 (deviation coordinates: x_1 = B u0 + c), a fraction f.
      const Vec step = f * (p.B * u0 + now.c);
      EXPECT_LT((x1 - step).cwiseAbs().maxCoeff(), 1e-12);
      outer_loop_parameters(p, x + step, t + f * p.dt, sample, true, expected);
      EXPECT_LT(max_diff(next, expected), 1e-11) << "trial " << trial << ", fraction " << f;
    }
    Vec delta(6);
    for (int i = 0; i < 6; ++i) delta(i) = 0.5 * normal(rng);
    perturb_parameters(p, now, delta, next);
    outer_loop_parameters(p, x + delta, t, sample, true, expected);
    EXPECT_LT(max_diff(next, expected), 1e-11) << "trial " << trial;
  }
}

// A circle faster than the velocity bound, flown on the model itself at 100 Hz under a growing
// database with one hand-over per miss (the controller answers from the next tick).
struct FlightResult {
  long misses = 0;
  long database_ticks = 0;
  double worst_command_error = 0.0;
  LearningStatistics stats;
  DatabaseData grown;
};

FlightResult fly(const LearningOptions& lo, int ticks) {
  const DatabaseData base = outer_data();
  const MpcProblem& p = base.problem;
  std::string err;
  auto learner = LearningController::create(DatabaseBuilder(base).finish(), lo, &err);
  EXPECT_TRUE(learner) << err;
  FlightResult out;
  if (!learner) return out;
  const OuterLoopModel model;
  const DiscreteAffineModel plant = discretize(model, Vec::Zero(6), model.hover_input(), 0.01);
  const CondensedMpc mpc(p);
  DualActiveSetQp exact(mpc.n(), mpc.m());
  EXPECT_TRUE(exact.setup(mpc.H(), mpc.Gamma()));
  auto sample = [](double t) {
    const double radius = 2.0, speed = 2.5, w = speed / radius;
    TranslationalReference r;
    r.p = Vec3(radius * std::cos(w * t), radius * std::sin(w * t), 2.0 + 0.3 * std::sin(t));
    r.v = Vec3(-speed * std::sin(w * t), speed * std::cos(w * t), 0.3 * std::cos(t));
    r.a = Vec3(-speed * w * std::cos(w * t), -speed * w * std::sin(w * t), -0.3 * std::sin(t));
    return r;
  };
  QueryOptions qo;
  qo.candidate_budget = 0;
  qo.cold_budget = 0;
  qo.miss = MissPolicy::kSoftFallback;
  MpcParameters params = MpcParameters::nominal(p);
  Vec x = Vec::Zero(6), u(3), h(mpc.n()), gamma(mpc.m());
  x.head<3>() = sample(0.0).p;
  for (int k = 0; k < ticks; ++k) {
    outer_loop_parameters(p, x, 0.01 * k, sample, true, params);
    const QueryResult r = learner->query(params, qo, u);
    if (r.status == QueryStatus::kDatabase) {
      ++out.database_ticks;
      mpc.linear_term(params, h);
      mpc.bounds(params, gamma);
      EXPECT_EQ(exact.solve(h, gamma), QpStatus::kOptimal);
      out.worst_command_error =
          std::max(out.worst_command_error, (u - exact.solution().head(3)).cwiseAbs().maxCoeff());
    } else {
      ++out.misses;
      EXPECT_TRUE(learner->flush(std::chrono::milliseconds(20000)));
    }
    x = plant.A * x + plant.B * u;
  }
  EXPECT_TRUE(learner->flush(std::chrono::milliseconds(20000)));
  out.stats = learner->statistics();
  out.grown = learner->snapshot()->data();
  return out;
}

LearningOptions anticipating() {
  LearningOptions lo;
  lo.publish_interval = std::chrono::milliseconds(0);
  lo.anticipation_steps = 8;
  lo.anticipation_substeps = 4;
  lo.perturbations = 8;
  lo.perturbation_sigma = Vec(6);
  lo.perturbation_sigma << 0.3, 0.3, 0.3, 0.3, 0.3, 0.3;
  return lo;
}

TEST(Anticipation, GrowthStaysExactAndMissesLessThanAlg1Alone) {
  LearningOptions plain;
  plain.publish_interval = std::chrono::milliseconds(0);
  const int ticks = 1500;
  const FlightResult alg1 = fly(plain, ticks);
  const FlightResult ahead = fly(anticipating(), ticks);
  EXPECT_EQ(alg1.stats.anticipated_added, 0u);
  EXPECT_GT(ahead.stats.anticipated_added, 0u);
  EXPECT_GT(alg1.misses, 0);
  EXPECT_LT(ahead.misses, alg1.misses);
  EXPECT_LT(alg1.worst_command_error, 1e-9);
  EXPECT_LT(ahead.worst_command_error, 1e-9);
  EXPECT_EQ(alg1.database_ticks + alg1.misses, ticks);
  EXPECT_EQ(ahead.database_ticks + ahead.misses, ticks);
  // The grown database is a function of the flight: the same tables twice.
  const FlightResult again = fly(anticipating(), ticks);
  EXPECT_EQ(again.misses, ahead.misses);
  ASSERT_EQ(again.grown.tables.size(), ahead.grown.tables.size());
  for (std::size_t t = 0; t < ahead.grown.tables.size(); ++t) {
    EXPECT_EQ(again.grown.tables[t].active_rows, ahead.grown.tables[t].active_rows);
    EXPECT_EQ(again.grown.tables[t].matrices, ahead.grown.tables[t].matrices);
  }
}

TEST(Anticipation, BadOptionsAreRefused) {
  const DatabaseData empty = DatabaseBuilder(outer_data()).finish();
  auto refused = [&](LearningOptions lo, const std::string& part) {
    std::string err;
    EXPECT_FALSE(LearningController::create(empty, lo, &err));
    EXPECT_NE(err.find(part), std::string::npos) << err;
  };
  LearningOptions lo = anticipating();
  lo.anticipation_steps = -1;
  refused(lo, "options.anticipation_steps");
  lo = anticipating();
  lo.anticipation_substeps = 0;
  refused(lo, "options.anticipation_substeps");
  lo = anticipating();
  lo.perturbation_sigma = Vec::Ones(5);
  refused(lo, "options.perturbation_sigma");
  lo = anticipating();
  lo.perturbation_sigma(2) = -0.1;
  refused(lo, "options.perturbation_sigma");
  lo = anticipating();
  lo.perturbation_sigma(0) = std::nan("");
  refused(lo, "options.perturbation_sigma");
}

}  // namespace
}  // namespace epc
