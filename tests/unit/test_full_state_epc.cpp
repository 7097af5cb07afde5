// Full-state EPC (report sections 2.1.1, 2.6.1): the run-time parameters of the 12-state MPC
// in the yaw-aligned frame with the linearization residual in c~, and databases built and
// queried for it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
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
#include "epc/qp/dual_active_set.hpp"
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

// A circle flown at 12.5 m/s^2 (about 0.9 rad of tilt), sampled as the MPC samples it: the
// flat outputs of p(t) = (R cos wt, R sin wt, 1) and the yaw psi(t) = yaw0 + yaw_rate t.
std::vector<StateReference> circle_refs(double dt, int n, double yaw0, double yaw_rate,
                                        double t0 = 0.0) {
  const double R = 2.0, w = 2.5;
  std::vector<StateReference> refs(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double t = t0 + dt * k, c = std::cos(w * t), s = std::sin(w * t);
    StateReference& r = refs[static_cast<std::size_t>(k)];
    r.p = Vec3(R * c, R * s, 1.0);
    r.v = R * w * Vec3(-s, c, 0);
    r.flat.a = R * w * w * Vec3(-c, -s, 0);
    r.flat.j = R * w * w * w * Vec3(s, -c, 0);
    r.flat.s = R * w * w * w * w * Vec3(c, s, 0);
    r.flat.yaw = yaw0 + yaw_rate * t;
    r.flat.yaw_rate = yaw_rate;
  }
  return refs;
}

// The vehicle exactly on the reference at t = 0 (flatness attitude and rates, the flatness
// thrust as the operating thrust).
Vec state_on(const VehicleParams& v, const StateReference& r, FullStateParameters& f) {
  Feedforward ff;
  flat_feedforward(v, r.flat, ff);
  Vec x(12);
  x << r.p, r.v, ff.attitude, ff.body_rates;
  f.set_operating_thrust(ff.thrust * ff.rotation(2, 2));
  return x;
}

// With feedforward the residual is taken along the reference, so the QP's model flies the
// reference itself: from a state on it, the flatness inputs (uref) predict the reference
// positions to a few millimetres over the 0.6 s horizon at 0.9 rad of tilt. A single residual
// at the current state (the folded offsets left out, which is what r - r_folded measures)
// misses by decimetres: the hover Jacobian about the current tilt gets the horizontal push of
// the later tilts wrong.
TEST(FullStateParameters, ResidualAlongTheReferencePredictsTheReference) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  double folded[2] = {0, 0};
  for (int h = 0; h < 2; ++h) {
    const double dt = h == 0 ? 0.025 : 0.0125;
    compiler::ProjectConfig c2 = full_state_config();
    c2.problem.dt = dt;
    c2.problem.horizon *= h + 1;  // the same 0.6 s
    const MpcProblem p = compiler::build_problem(c2.problem, v);
    FullStateParameters f(p, v);
    const CondensedMpc cm(p);
    const auto refs = circle_refs(p.dt, p.N + 1, 0.3, 0.0);
    const Vec x = state_on(v, refs[0], f);
    MpcParameters th = MpcParameters::nominal(p);
    f.form(x, refs.data(), FeedforwardSwitch{true, true}, th);
    Vec pred(p.N * 12);
    cm.predict(th.uref, th.c, pred);
    double plain = 0;
    const double c0 = std::cos(x(8)), s0 = std::sin(x(8));
    for (int k = 1; k <= p.N; ++k) {
      const Vec3 d = refs[static_cast<std::size_t>(k)].p - x.head<3>();
      const Vec3 aligned(c0 * d.x() + s0 * d.y(), -s0 * d.x() + c0 * d.y(), d.z());
      const auto pk = pred.segment<3>(12 * (k - 1));
      // The folded reference is the reference less the offsets; the model plus the offsets
      // is pred + (r - r_folded).
      const Vec3 with_offsets = pk + (aligned - th.r.segment<3>(12 * (k - 1)));
      folded[h] = std::max(folded[h], (with_offsets - aligned).norm());
      plain = std::max(plain, (pk - aligned).norm());
    }
    EXPECT_LT(folded[h], 5e-3) << "dt " << dt;
    EXPECT_GT(plain, 30.0 * folded[h]) << "dt " << dt;
  }
  // The remaining error is the step's: halving dt divides it by about four.
  EXPECT_GT(folded[0] / folded[1], 3.0) << folded[0] << " " << folded[1];
}

// The nonlinear flight of inputs U (the MPC's: vertical thrust held over each step, torques) from
// the aligned state x: the positions at the N steps, RK4 with the thrust along z_B recomputed
// from the vertical thrust at every stage.
std::vector<Vec3> fly_plan(const FullStateModel& model, const Vec& x, const Vec& U, double dt) {
  const int N = static_cast<int>(U.size()) / 4;
  std::vector<Vec3> out;
  Vec s = x, k1(12), k2(12), k3(12), k4(12), w(4);
  const auto f = [&](const Vec& y, const Vec& u, Vec& d) {
    w = u;
    w(0) /= std::cos(y(6)) * std::cos(y(7));
    model.f(y, w, d);
  };
  const int sub = 20;
  const double h = dt / sub;
  for (int k = 0; k < N; ++k) {
    const Vec u = U.segment(4 * k, 4);
    for (int i = 0; i < sub; ++i) {
      f(s, u, k1);
      f(s + 0.5 * h * k1, u, k2);
      f(s + 0.5 * h * k2, u, k3);
      f(s + h * k3, u, k4);
      s += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    out.push_back(s.head<3>());
  }
  return out;
}

// Off the reference, the residual along the last plan predicts what the MPC's own plan does far
// better than the residual along the reference. The vehicle starts on the 0.9 rad circle yawed
// away from its heading and tilted off its attitude, and flies it for 0.15 s under the exact QP
// with the residual along its plans. Then, at the same state, each former's QP plan is
// integrated through the nonlinear model and compared with the QP's prediction of it. The plan
// is a fixed point the ticks converge to: linearized along its own predicted path, the model
// reproduces the nonlinear flight of that path to second order in dt, wherever the reference is.
TEST(FullStateParameters, ResidualAlongThePlanPredictsTheFlightOffTheReference) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  const MpcProblem p = compiler::build_problem(cfg.problem, v);
  const FullStateModel model(v);
  const CondensedMpc cm(p);
  DualActiveSetQp qp(cm.n(), cm.m());
  ASSERT_TRUE(qp.setup(cm.H(), cm.Gamma()));
  const double tick = 0.01;
  const int ticks = 15;
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int cases = test::trials(12);
  double worst_plan = 0, smallest_ratio = 1e300;
  for (int c = 0; c < cases; ++c) {
    FullStateParameters along_plan(p, v), along_ref(p, v);
    Vec x = state_on(v, circle_refs(p.dt, 1, 0.0, 0.0)[0], along_plan);
    x(8) += (0.2 + 0.2 * std::abs(u(rng))) * (u(rng) < 0 ? -1.0 : 1.0);  // yaw error
    x(6) += 0.15 * u(rng);
    x(7) += 0.15 * u(rng);
    const FeedforwardSwitch ff;
    MpcParameters th = MpcParameters::nominal(p);
    Vec h(cm.n()), g(cm.m()), w(4);
    RungeKuttaWorkspace rk(12);
    for (int k = 0; k < ticks; ++k) {
      const auto refs = circle_refs(p.dt, p.N + 1, 0.0, 0.0, k * tick);
      along_plan.form(x, refs.data(), ff, th);
      EXPECT_EQ(along_plan.used_plan(), k > 0);
      cm.linear_term(th, h);
      cm.bounds(th, g);
      ASSERT_EQ(qp.solve(h, g, IndexSpan{}), QpStatus::kOptimal) << "case " << c << " tick " << k;
      const Vec U = qp.solution();
      along_plan.set_plan(U.data(), static_cast<int>(U.size()), tick);
      along_plan.set_operating_thrust(U(0));
      w = U.head(4);
      along_plan.to_wrench(w);
      rk4_step(model, x, w, tick, 10, x, rk);
    }
    // The next tick, formed both ways at the same state and operating thrust.
    const auto refs = circle_refs(p.dt, p.N + 1, 0.0, 0.0, ticks * tick);
    along_ref.set_operating_thrust(along_plan.operating_thrust());
    double err[2];
    for (int m = 0; m < 2; ++m) {
      FullStateParameters& f = m == 0 ? along_plan : along_ref;
      f.form(x, refs.data(), ff, th);
      EXPECT_EQ(f.used_plan(), m == 0);
      cm.linear_term(th, h);
      cm.bounds(th, g);
      ASSERT_EQ(qp.solve(h, g, IndexSpan{}), QpStatus::kOptimal);
      const Vec U = qp.solution();
      Vec pred(p.N * 12);
      cm.predict(U, th.c, pred);
      const Vec xc = f.aligned_state();
      const std::vector<Vec3> truth = fly_plan(model, xc, U, p.dt);
      const double c0 = std::cos(x(8)), s0 = std::sin(x(8));
      err[m] = 0;
      for (int k = 1; k <= p.N; ++k) {
        // The model's prediction is the one-c prediction plus the fold's offsets, which are the
        // reference less the folded reference (r).
        const Vec3 d = refs[static_cast<std::size_t>(k)].p - x.head<3>();
        const Vec3 aligned(c0 * d.x() + s0 * d.y(), -s0 * d.x() + c0 * d.y(), d.z());
        const Vec3 predicted =
            pred.segment<3>(12 * (k - 1)) + (aligned - th.r.segment<3>(12 * (k - 1)));
        const Vec3 flown = truth[static_cast<std::size_t>(k - 1)] - xc.head<3>();
        err[m] = std::max(err[m], (predicted - flown).norm());
      }
    }
    worst_plan = std::max(worst_plan, err[0]);
    smallest_ratio = std::min(smallest_ratio, err[1] / err[0]);
    EXPECT_LT(err[0], 0.25 * err[1]) << "case " << c << ": " << err[0] << " vs " << err[1];
  }
  std::printf("worst plan error %.4f m, smallest ratio %.2f\n", worst_plan, smallest_ratio);
}

// A plan serves one form(): without a new one the next tick is along the reference again, and a
// plan is ignored when it does not fit (short, non-finite, an age outside the horizon).
TEST(FullStateParameters, APlanServesOneTickAndBadPlansAreIgnored) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  const MpcProblem p = compiler::build_problem(cfg.problem, v);
  FullStateParameters f(p, v);
  const auto refs = circle_refs(p.dt, p.N + 1, 0.0, 0.0);
  const Vec x = state_on(v, refs[0], f);
  MpcParameters th = MpcParameters::nominal(p);
  Vec U = Vec::Constant(4 * p.N, 0.0);
  for (int k = 0; k < p.N; ++k) U(4 * k) = 40.0;
  const FeedforwardSwitch on, off{true, false};
  const auto used_after = [&](const double* plan, int size, double age,
                              const FeedforwardSwitch& before) {
    f.form(x, refs.data(), before, th);
    f.set_plan(plan, size, age);
    f.form(x, refs.data(), on, th);
    return f.used_plan();
  };
  EXPECT_TRUE(used_after(U.data(), static_cast<int>(U.size()), 0.01, on));
  f.form(x, refs.data(), on, th);
  EXPECT_FALSE(f.used_plan());  // served once
  EXPECT_FALSE(used_after(U.data(), static_cast<int>(U.size()) - 4, 0.01, on));
  EXPECT_FALSE(used_after(U.data(), static_cast<int>(U.size()), 0.0, on));
  EXPECT_FALSE(used_after(U.data(), static_cast<int>(U.size()), p.N * p.dt, on));
  EXPECT_FALSE(used_after(U.data(), static_cast<int>(U.size()), 0.01, off));  // nothing folded
  Vec bad = U;
  bad(7) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(used_after(bad.data(), static_cast<int>(bad.size()), 0.01, on));
  f.form(x, refs.data(), on, th);
  f.set_plan(U.data(), static_cast<int>(U.size()), 0.01);
  f.clear_plan();
  f.form(x, refs.data(), on, th);
  EXPECT_FALSE(f.used_plan());
  EXPECT_TRUE(th.r.allFinite());
}

// The plan's path is carried into the next tick's frame by the change of heading, wrapped: an
// estimate whose yaw jumps from +pi to -pi between the ticks (the same heading) forms the same
// parameters as one that keeps counting.
TEST(FullStateParameters, PlanPathIsContinuousAcrossTheYawWrap) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  const MpcProblem p = compiler::build_problem(cfg.problem, v);
  const auto refs0 = circle_refs(p.dt, p.N + 1, kPi - 0.02, 1.0);
  const auto refs1 = circle_refs(p.dt, p.N + 1, kPi - 0.02, 1.0, 0.01);
  MpcParameters th[2] = {MpcParameters::nominal(p), MpcParameters::nominal(p)};
  for (int m = 0; m < 2; ++m) {
    FullStateParameters f(p, v);
    Vec x = state_on(v, refs0[0], f);
    x(8) = kPi - 0.005;
    f.form(x, refs0.data(), FeedforwardSwitch{}, th[m]);
    Vec U = Vec::Zero(4 * p.N);
    for (int k = 0; k < p.N; ++k) U.segment<4>(4 * k) << 45.0, 0.3, -0.2, 0.1;
    f.set_plan(U.data(), static_cast<int>(U.size()), 0.01);
    x(8) = m == 0 ? kPi + 0.005 : -kPi + 0.005;
    f.form(x, refs1.data(), FeedforwardSwitch{}, th[m]);
    ASSERT_TRUE(f.used_plan());
  }
  EXPECT_LT((th[0].r - th[1].r).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((th[0].gx - th[1].gx).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((th[0].c - th[1].c).cwiseAbs().maxCoeff(), 1e-9);
}

// The residual follows the reference only as far as the rotors can: the 0.9 rad circle asks
// for 61 N throughout, so under a 50 N limit no step is folded (the folded reference is the
// reference itself) and under 70 N every one is. The project's limit is the vehicle's rotors.
TEST(FullStateParameters, ResidualAlongTheReferenceStopsWhereTheRotorsCannotFollow) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  EXPECT_DOUBLE_EQ(cfg.problem.feedforward.thrust_limit, 6 * 13.0);
  const MpcProblem p = compiler::build_problem(cfg.problem, v);
  FullStateParameters f(p, v);
  const auto refs = circle_refs(p.dt, p.N + 1, 0.0, 0.0);
  double shift[2];
  for (int h = 0; h < 2; ++h) {
    const Vec x = state_on(v, refs[0], f);
    FeedforwardSwitch ff;
    ff.thrust_limit = h == 0 ? 50.0 : 70.0;
    MpcParameters th = MpcParameters::nominal(p);
    f.form(x, refs.data(), ff, th);
    shift[h] = 0;
    for (int k = 1; k <= p.N; ++k) {
      const Vec3 d = refs[static_cast<std::size_t>(k)].p - x.head<3>();
      shift[h] = std::max(shift[h], (d - th.r.segment<3>(12 * (k - 1))).norm());
    }
  }
  EXPECT_EQ(shift[0], 0.0);
  EXPECT_GT(shift[1], 0.1);
}

// The artifact records the thrust limit with the feedforward switch, so that replays and
// onboard queries form the parameters the database was explored with.
TEST(FullStateParameters, ArtifactRecordsTheFeedforwardThrustLimit) {
  DatabaseData data;
  EXPECT_TRUE(std::isinf(compiler::recorded_feedforward(data).thrust_limit));
  EXPECT_FALSE(compiler::recorded_feedforward(data).along_plan);  // explored along the reference
  FeedforwardSwitch ff{true, false, 70.0, true};
  compiler::record_feedforward(ff, data);
  const FeedforwardSwitch back = compiler::recorded_feedforward(data);
  EXPECT_TRUE(back.input);
  EXPECT_FALSE(back.state);
  EXPECT_EQ(back.thrust_limit, 70.0);
  EXPECT_TRUE(back.along_plan);
}

// The tilt references are decomposed at the vehicle's own heading: with the vehicle yawed away
// from the reference, roll and pitch still point the thrust along a + g e_z, the direction the
// position needs.
TEST(FullStateParameters, TiltReferencePointsTheThrustAtTheVehicleHeading) {
  const compiler::ProjectConfig cfg = full_state_config();
  const VehicleParams& v = cfg.vehicle.params;
  const MpcProblem p = compiler::build_problem(cfg.problem, v);
  FullStateParameters f(p, v);
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int c = 0; c < test::trials(20); ++c) {
    const auto refs = circle_refs(p.dt, p.N + 1, 3.0 * u(rng), 0.5 * u(rng));
    Vec x = state_on(v, refs[0], f);
    x(8) += 0.6 * u(rng);  // yawed away from the reference
    MpcParameters th = MpcParameters::nominal(p);
    f.form(x, refs.data(), FeedforwardSwitch{true, true}, th);
    // The shifted heading of step k, relative to the vehicle's, is yaw_k - yaw_1.
    for (int k = 1; k <= p.N; ++k) {
      const StateReference& r = refs[static_cast<std::size_t>(k)];
      const auto xr = f.reference_states().col(k);
      const double roll = xr(6), pitch = xr(7), heading = x(8) + xr(8);
      EXPECT_NEAR(xr(8), r.flat.yaw - refs[1].flat.yaw, 1e-12);
      const Vec3 body_z(
          std::cos(roll) * std::sin(pitch) * std::cos(heading) + std::sin(roll) * std::sin(heading),
          std::cos(roll) * std::sin(pitch) * std::sin(heading) - std::sin(roll) * std::cos(heading),
          std::cos(roll) * std::cos(pitch));
      const Vec3 want = (r.flat.a + Vec3(0, 0, v.gravity)).normalized();
      EXPECT_LT((body_z - want).norm(), 1e-9) << "case " << c << " step " << k;
    }
  }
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
  Vec U = Vec::Zero(4 * p.N);
  for (int k = 0; k < p.N; ++k) U(4 * k) = 38.0;
  test::AllocationCounter count;
  f.form(x, refs.data(), FeedforwardSwitch{}, th);  // along the reference
  f.to_wrench(u);
  f.set_plan(U.data(), static_cast<int>(U.size()), 0.01);
  f.form(x, refs.data(), FeedforwardSwitch{}, th);  // along the plan
  EXPECT_EQ(count.stop(), 0u);
  EXPECT_TRUE(f.used_plan());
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
