// Full-state EPC (report sections 2.1.1, 2.6.1): the run-time parameters of the 12-state MPC
// in the yaw-aligned frame with the linearization residual in c~, and databases built and
// queried for it.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "epc/compiler/config.hpp"
#include "epc/compiler/experiment/controllers.hpp"
#include "epc/compiler/explore/build_config.hpp"
#include "epc/compiler/explore/evaluate.hpp"
#include "epc/compiler/explore/exploration.hpp"
#include "epc/compiler/explore/flight.hpp"
#include "epc/control/full_state_parameters.hpp"
#include "epc/db/builder.hpp"
#include "epc/dynamics/integrate.hpp"
#include "support/alloc_counter.hpp"
#include "support/trials.hpp"

namespace epc {
namespace {

using compiler::ProblemConfig;

compiler::ProjectConfig full_state_config() {
  return compiler::load_project_config(EPC_SOURCE_DIR "/datasets/configs/full_state.yaml");
}

MpcProblem problem_with_dt(double dt) {
  compiler::ProjectConfig cfg = full_state_config();
  cfg.problem.dt = dt;
  return compiler::build_problem(cfg.problem, cfg.vehicle.params);
}

Vec random_state(std::mt19937_64& rng, double tilt) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vec x(12);
  for (int i = 0; i < 3; ++i) x(i) = 3.0 * u(rng);
  for (int i = 3; i < 6; ++i) x(i) = 2.0 * u(rng);
  x(6) = tilt * u(rng);
  x(7) = tilt * u(rng);
  x(8) = 3.0 * u(rng);
  for (int i = 9; i < 12; ++i) x(i) = 1.0 * u(rng);
  return x;
}

std::vector<StateReference> random_refs(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<StateReference> refs(static_cast<std::size_t>(n));
  for (auto& r : refs) {
    r.p = Vec3(u(rng), u(rng), 1 + u(rng));
    r.v = Vec3(u(rng), u(rng), u(rng));
    r.flat.a = 2.0 * Vec3(u(rng), u(rng), u(rng));
    r.flat.j = Vec3(u(rng), u(rng), u(rng));
    r.flat.s = Vec3(u(rng), u(rng), u(rng));
    r.flat.yaw = 3.0 * u(rng);
    r.flat.yaw_rate = u(rng);
  }
  return refs;
}

Mat3 rot_z(double a) {
  Mat3 R;
  R << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return R;
}

// e^{Ac dt} = I + Ac Gamma, and B = Gamma Bc: Gamma is the integral the discretization used.
TEST(FullStateParameters, GammaIsTheIntegratedExponentialOfTheProblem) {
  const compiler::ProjectConfig cfg = full_state_config();
  const MpcProblem p = compiler::build_problem(cfg.problem, cfg.vehicle.params);
  const FullStateParameters f(p, cfg.vehicle.params);
  ASSERT_TRUE(f.valid());
  const FullStateModel model(cfg.vehicle.params);
  Mat Ac(12, 12), Bc(12, 4);
  model.jacobians(Vec::Zero(12), model.hover_input(), Ac, Bc);
  EXPECT_LT((Mat::Identity(12, 12) + Ac * f.gamma() - p.A).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((f.gamma() * Bc - p.B).cwiseAbs().maxCoeff(), 1e-12);
}

// The one-step prediction of the QP's model, x_c + B u + c, against an RK4 integration of the
// nonlinear model (eq. 2.4-2.9) from the same state under the same wrench, with the residual
// evaluated at the applied thrust (the operating thrust, as in closed loop): the error is the
// linearization's, second order in the step, so halving dt divides it by about four.
TEST(FullStateParameters, OneStepPredictionConvergesAtSecondOrder) {
  const compiler::ProjectConfig cfg = full_state_config();
  const FullStateModel model(cfg.vehicle.params);
  std::mt19937_64 rng(11);
  const int cases = test::trials(40);
  int checked = 0;
  for (int c = 0; c < cases; ++c) {
    const Vec x = random_state(rng, 0.5);
    const double mg = cfg.vehicle.params.mass * cfg.vehicle.params.gravity;
    const double thrust = mg * std::uniform_real_distribution<double>(0.6, 1.6)(rng);
    double err[2];
    for (int h = 0; h < 2; ++h) {
      const double dt = h == 0 ? 0.02 : 0.01;
      const MpcProblem p = problem_with_dt(dt);
      FullStateParameters f(p, cfg.vehicle.params);
      const auto refs = random_refs(rng, p.N + 1);
      MpcParameters th = MpcParameters::nominal(p);
      f.set_operating_thrust(thrust);
      f.form(x, refs.data(), FeedforwardSwitch{}, th);
      // The input in the MPC's terms: vertical thrust, no torque.
      Vec u = Vec::Zero(4);
      u(0) = thrust;
      const Vec predicted = f.aligned_state() + p.B * u + th.c;
      Vec wrench = u;
      f.to_wrench(wrench);
      Vec truth = f.aligned_state();
      RungeKuttaWorkspace ws(12);
      rk4_step(model, truth, wrench, dt, 20, truth, ws);
      err[h] = (predicted - truth).norm();
    }
    if (err[0] < 1e-10) continue;  // nothing second order to measure
    ++checked;
    EXPECT_GT(err[0] / err[1], 3.0) << "case " << c << ": " << err[0] << " " << err[1];
    EXPECT_LT(err[0] / err[1], 5.0) << "case " << c;
  }
  EXPECT_GT(checked, 0);
}

// Rotating the vehicle and its reference about the vertical by any angle leaves every QP
// parameter unchanged: one (A, B) serves every heading.
TEST(FullStateParameters, ParametersAreInvariantUnderYawRotation) {
  const compiler::ProjectConfig cfg = full_state_config();
  const MpcProblem p = compiler::build_problem(cfg.problem, cfg.vehicle.params);
  FullStateParameters f(p, cfg.vehicle.params);
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> ang(-3.14159, 3.14159);
  for (int c = 0; c < test::trials(50); ++c) {
    const Vec x = random_state(rng, 0.6);
    const auto refs = random_refs(rng, p.N + 1);
    MpcParameters a = MpcParameters::nominal(p), b = a;
    f.form(x, refs.data(), FeedforwardSwitch{}, a);
    const double alpha = ang(rng);
    const Mat3 R = rot_z(alpha);
    Vec xr = x;
    xr.segment<3>(0) = R * x.segment<3>(0);
    xr.segment<3>(3) = R * x.segment<3>(3);
    xr(8) = x(8) + alpha;
    auto rr = refs;
    for (auto& r : rr) {
      r.p = R * r.p;
      r.v = R * r.v;
      r.flat.a = R * r.flat.a;
      r.flat.j = R * r.flat.j;
      r.flat.s = R * r.flat.s;
      r.flat.yaw += alpha;
    }
    f.form(xr, rr.data(), FeedforwardSwitch{}, b);
    EXPECT_LT((a.r - b.r).cwiseAbs().maxCoeff(), 1e-9) << c;
    EXPECT_LT((a.c - b.c).cwiseAbs().maxCoeff(), 1e-12) << c;
    EXPECT_LT((a.uref - b.uref).cwiseAbs().maxCoeff(), 1e-9) << c;
    EXPECT_LT((a.gx - b.gx).cwiseAbs().maxCoeff(), 1e-12) << c;
  }
}

// Feedforward off: hover input references and level attitude references.
TEST(FullStateParameters, FeedforwardSwitchOffGivesHoverReferences) {
  const compiler::ProjectConfig cfg = full_state_config();
  const MpcProblem p = compiler::build_problem(cfg.problem, cfg.vehicle.params);
  FullStateParameters f(p, cfg.vehicle.params);
  std::mt19937_64 rng(13);
  Vec x = random_state(rng, 0.0);
  x.tail<3>().setZero();
  const auto refs = random_refs(rng, p.N + 1);
  MpcParameters th = MpcParameters::nominal(p);
  f.form(x, refs.data(), FeedforwardSwitch{false, false}, th);
  const double mg = cfg.vehicle.params.mass * cfg.vehicle.params.gravity;
  for (int k = 0; k < p.N; ++k) {
    EXPECT_EQ(th.uref(4 * k), mg);
    EXPECT_EQ(th.uref.segment<3>(4 * k + 1).norm(), 0.0);
    // Attitude and rate references are level / zero: relative to the level start, zero.
    EXPECT_EQ(th.r(12 * k + 6), 0.0);
    EXPECT_EQ(th.r(12 * k + 7), 0.0);
    EXPECT_EQ(th.r.segment<3>(12 * k + 9).norm(), 0.0);
  }
  // With feedforward the thrust reference is the flatness thrust's vertical part, m (a_z + g).
  f.form(x, refs.data(), FeedforwardSwitch{true, true}, th);
  const double m = cfg.vehicle.params.mass, g = cfg.vehicle.params.gravity;
  const double expect = 0.5 * m * (refs[0].flat.a.z() + g + refs[1].flat.a.z() + g);
  EXPECT_NEAR(th.uref(0), expect, 1e-9 * expect);
}

TEST(FullStateParameters, FormDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const compiler::ProjectConfig cfg = full_state_config();
  const MpcProblem p = compiler::build_problem(cfg.problem, cfg.vehicle.params);
  FullStateParameters f(p, cfg.vehicle.params);
  std::mt19937_64 rng(14);
  const Vec x = random_state(rng, 0.4);
  const auto refs = random_refs(rng, p.N + 1);
  MpcParameters th = MpcParameters::nominal(p);
  Vec u = Vec::Zero(4);
  test::AllocationCounter count;
  f.form(x, refs.data(), FeedforwardSwitch{}, th);
  f.to_wrench(u);
  EXPECT_EQ(count.stop(), 0u);
}

// A full-state database explored on the rigid body answers the flights it was explored on,
// and on a hit returns the exact MPC's command (EpcController checks every tick against an
// exact solve).
TEST(FullStateDatabase, ExploredDatabaseAnswersAsTheExactMpc) {
  const compiler::ProjectConfig cfg = full_state_config();
  DatabaseData base = compiler::database_data(cfg.vehicle, cfg.problem);
  compiler::PlantConfig plant;
  const auto plants = compiler::make_plants(plant, cfg.vehicle, "full_state");
  compiler::ExperienceFlier flier(base);
  DatabaseBuilder builder(base);
  compiler::FlightOptions fo;
  fo.settle_time = 0.5;
  const compiler::CircleTrajectory circle(1.5, 2.0, 1.0, 3.0);
  const compiler::BackAndForthLine line(Vec3(0, 0, 1), Vec3(2, 1, 0.5), 1.2, 3.0);
  const compiler::Trajectory* trajs[2] = {&circle, &line};
  for (int i = 0; i < 2; ++i) {
    const auto pl = plants->make(static_cast<std::uint64_t>(i));
    const compiler::FlightExperience fx =
        flier.fly(*trajs[i], *pl, fo, static_cast<std::uint64_t>(i));
    EXPECT_EQ(fx.qp_failures, 0);
    EXPECT_GT(fx.ticks, 300);
    ASSERT_EQ(builder.absorb(fx.content), "");
  }
  std::string error;
  std::shared_ptr<const Database> db = Database::create(builder.finish(), &error);
  ASSERT_TRUE(db) << error;
  for (int i = 0; i < 2; ++i) {
    compiler::EpcController epc(db, FeedforwardSwitch{}, true, false);
    const auto pl = plants->make(static_cast<std::uint64_t>(i));
    const compiler::ReferenceSample r0 = trajs[i]->sample(0.0);
    pl->reset(r0.p, r0.v, r0.yaw);
    Vec x(12), plan;
    for (int k = 0; k < 350; ++k) {
      const double t = 0.01 * k;
      pl->estimate(x);
      const int used = epc.command(x, *trajs[i], t, plan);
      const compiler::ReferenceSample ref = trajs[i]->sample(t);
      pl->apply(compiler::PlantCommand{plan.head(used), 0.025, &ref});
    }
    EXPECT_GT(static_cast<double>(epc.stats.hits) / static_cast<double>(epc.stats.ticks), 0.95);
    EXPECT_GT(epc.stats.compared, 300);
    EXPECT_LT(epc.stats.max_deviation, 1e-8);
  }
}

}  // namespace
}  // namespace epc
