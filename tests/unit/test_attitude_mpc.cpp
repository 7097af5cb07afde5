// The cascaded EPC's inner loop: the inner problem's numbers (torque box against the mixer,
// first-step law against the exploration's PD), the runtime parameter former (against the
// nonlinear model's flow and the linear-model reduction), the exact mode against Ipopt, the
// database mode against the exact mode, the reference horizon the simulator builds from the
// outer plan, closed-loop steps and constraints, and allocation-free ticks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "epc/compiler/config.hpp"
#include "epc/compiler/control/attitude_mpc.hpp"
#include "epc/compiler/ipopt_qp.hpp"
#include "epc/compiler/sim/mixer.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/control/attitude_parameters.hpp"
#include "epc/control/feedforward.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/inner_loop.hpp"
#include "epc/dynamics/integrate.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/dynamics/rotation.hpp"
#include "support/alloc_counter.hpp"
#include "support/trials.hpp"

namespace epc::compiler {
namespace {

constexpr double kG = 9.81;

VehicleConfig hexarotor() {
  return load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
}
ProblemConfig inner_config() {
  return load_problem_config(EPC_SOURCE_DIR "/datasets/problems/inner_loop.yaml");
}
DatabaseData inner_base() {
  return database_data(hexarotor(), inner_config());
}

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Vec attitude_state(const Vec3& angles, const Vec3& rates) {
  Vec x = Vec::Zero(12);
  x.segment<3>(6) = angles;
  x.segment<3>(9) = rates;
  return x;
}

// The exploration's attitude PD (datasets/explorations/outer_loop.yaml).
AttitudeGains exploration_gains() {
  AttitudeGains g;
  g.kp = Vec3(900, 900, 100);
  g.kd = Vec3(48, 48, 16);
  return g;
}

SimulatorOptions clean_options(double max_tilt) {
  SimulatorOptions o;
  o.max_tilt = max_tilt;
  o.gains = exploration_gains();
  return o;
}

// --- the inner problem's numbers ------------------------------------------------------------

TEST(InnerProblem, ConfigHasTheDocumentedNumbers) {
  const ProblemConfig c = inner_config();
  EXPECT_EQ(c.model, "inner_loop");
  EXPECT_DOUBLE_EQ(c.dt, 0.005);  // the inner period
  EXPECT_EQ(c.horizon, 30);
  ASSERT_EQ(c.state_bounds.size(), 5u);
  // Report section 3.3.1: 1.3 rad on roll and pitch.
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(c.state_bounds[static_cast<std::size_t>(i)].index, i);
    EXPECT_DOUBLE_EQ(c.state_bounds[static_cast<std::size_t>(i)].upper, 1.3);
    EXPECT_DOUBLE_EQ(c.state_bounds[static_cast<std::size_t>(i)].lower, -1.3);
  }
  const MpcProblem p = build_problem(c, hexarotor().params);
  EXPECT_EQ(p.validate(), "");
  EXPECT_EQ(p.input_constraint_count(), 6 * 30);
  EXPECT_EQ(p.state_constraint_count(), 10 * 30);
}

// Every corner of the torque box, at the hover thrust, is allocated inside the rotor limits
// with margin: the MPC's bound never asks for more than the rotors give (independent of the
// arithmetic in the YAML comment: the Mixer's own pseudo-inverse and limits).
TEST(InnerProblem, TorqueBoxFitsTheRotorsAboutHover) {
  const VehicleConfig v = hexarotor();
  const ProblemConfig c = inner_config();
  const Mixer mixer(v.actuators);
  Vec f(mixer.rotor_count());
  double smallest_margin = INFINITY;
  for (int corner = 0; corner < 8; ++corner) {
    Wrench w;
    w(0) = v.params.hover_thrust();
    for (int i = 0; i < 3; ++i) w(1 + i) = (corner >> i & 1) ? c.input_upper(i) : c.input_lower(i);
    mixer.allocate(w, f);
    smallest_margin = std::min({smallest_margin, f.minCoeff() - v.actuators.min_thrust,
                                v.actuators.max_thrust - f.maxCoeff()});
    EXPECT_FALSE(mixer.mix(w, f)) << "corner " << corner << " saturates";
  }
  // At least 0.5 N per rotor left for thrust changes, and the box is not needlessly small:
  // it uses more than half of the 5.91 N a rotor has down to idle.
  EXPECT_GT(smallest_margin, 0.5);
  EXPECT_LT(smallest_margin, 0.5 * (v.params.hover_thrust() / 6 - v.actuators.min_thrust));
}

// The unconstrained first-step law of the inner MPC, divided by the inertia, is the
// exploration's attitude PD: kp 900, kd 48 on roll/pitch and 100, 16 on yaw (the weights were
// chosen for that; the PD's numbers are the independent truth here).
TEST(InnerProblem, FirstStepLawMatchesTheExplorationPd) {
  const DatabaseData base = inner_base();
  AttitudeParameters former(base.problem, base.vehicle);
  ASSERT_TRUE(former.valid()) << former.error();
  const CondensedMpc mpc(base.problem);
  const Eigen::LLT<Mat> llt(mpc.H());
  MpcParameters p = MpcParameters::nominal(base.problem);
  Vec h(mpc.n());
  const AttitudeTarget level;
  const Vec3 kp(900, 900, 100), kd(48, 48, 16);
  for (int axis = 0; axis < 3; ++axis) {
    const double inertia = base.vehicle.inertia(axis, axis);
    for (int rate = 0; rate < 2; ++rate) {
      Vec3 angles = Vec3::Zero(), rates = Vec3::Zero();
      const double e = 1e-6;  // small: the law is linear, the model's nonlinearity O(e)
      (rate ? rates : angles)(axis) = e;
      ASSERT_TRUE(former.form(attitude_state(angles, rates), &level, 1, p));
      mpc.linear_term(p, h);
      const Vec U = -llt.solve(h);
      const double gain = -U(axis) / (inertia * e);
      EXPECT_NEAR(gain, rate ? kd(axis) : kp(axis), 0.01 * (rate ? kd(axis) : kp(axis)))
          << "axis " << axis << (rate ? " kd" : " kp");
      // The axes are decoupled at hover: no torque on the others.
      for (int other = 0; other < 3; ++other) {
        if (other != axis) {
          EXPECT_NEAR(U(other), 0.0, 1e-9 * std::abs(U(axis)));
        }
      }
    }
  }
}

// --- the parameter former ------------------------------------------------------------------

// zoh_integral against a closed form (double integrator) and a quadrature of e^{Ac s}.
TEST(AttitudeParameters, ZohIntegralMatchesClosedFormAndQuadrature) {
  const double dt = 0.02;
  Mat Ac = Mat::Zero(2, 2);
  Ac(0, 1) = 1.0;
  const Mat G = zoh_integral(Ac, dt);
  ASSERT_EQ(G.rows(), 2);
  EXPECT_NEAR(G(0, 0), dt, 1e-16);
  EXPECT_NEAR(G(0, 1), dt * dt / 2, 1e-17);
  EXPECT_NEAR(G(1, 0), 0.0, 1e-17);
  EXPECT_NEAR(G(1, 1), dt, 1e-16);

  std::mt19937_64 rng(3);
  Mat M(4, 4);
  for (Index i = 0; i < 16; ++i) M(i) = uniform(rng, -20, 20);
  // Composite Simpson on e^{M s} = (e^{M h})^k, h = dt / n: error O(h^4 |M|^4).
  const int n = 400;
  const double hs = dt / n;
  const Mat step = [&] {
    Mat E = Mat::Identity(4, 4), term = Mat::Identity(4, 4);
    for (int k = 1; k < 30; ++k) {
      term = term * M * (hs / k);
      E += term;
    }
    return E;
  }();
  Mat sum = Mat::Zero(4, 4), Ek = Mat::Identity(4, 4);
  for (int k = 0; k <= n; ++k) {
    const double w = (k == 0 || k == n) ? 1.0 : (k % 2 ? 4.0 : 2.0);
    sum += w * Ek;
    Ek = Ek * step;
  }
  const Mat quad = sum * (hs / 3.0);
  const Mat Gm = zoh_integral(M, dt);
  EXPECT_LT((Gm - quad).norm(), 1e-9 * quad.norm());
  // e^{M dt} = I + M Gamma_d.
  EXPECT_LT((Mat::Identity(4, 4) + M * Gm - Ek * step.inverse()).norm(), 1e-10);
  EXPECT_EQ(zoh_integral(M, 0.0).size(), 0);
  EXPECT_EQ(zoh_integral(Mat::Zero(2, 3), dt).size(), 0);
}

// For a linear model the affine term c = Gamma_d f(x, 0) is (A - I) x, the outer loop's free
// motion term (compiler::outer_loop_parameters).
TEST(AttitudeParameters, LinearModelReducesToFreeMotion) {
  const OuterLoopModel outer;
  const double dt = 0.1;
  const DiscreteAffineModel d = discretize(outer, Vec::Zero(6), Vec::Zero(3), dt);
  Mat Ac(6, 6), Bc(6, 3);
  outer.jacobians(Vec::Zero(6), Vec::Zero(3), Ac, Bc);
  const Mat G = zoh_integral(Ac, dt);
  std::mt19937_64 rng(4);
  Vec x(6), f(6);
  for (int trial = 0; trial < 50; ++trial) {
    for (Index i = 0; i < 6; ++i) x(i) = uniform(rng, -5, 5);
    outer.f(x, Vec::Zero(3), f);
    const Vec c = G * f;
    const Vec free_motion = d.A * x - x;
    EXPECT_LT((c - free_motion).cwiseAbs().maxCoeff(), 1e-13 * (1 + x.norm()));
  }
  EXPECT_LT((G * Bc - d.B).norm(), 1e-15);

  // The inner-loop former too, where its model is linear: level, a rate about one principal
  // axis (no Euler-rate coupling, no gyroscopic torque). Then c = (A - I) x_c.
  const DatabaseData base = inner_base();
  AttitudeParameters former(base.problem, base.vehicle);
  MpcParameters p = MpcParameters::nominal(base.problem);
  const AttitudeTarget level;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 rates = Vec3::Zero();
    rates(axis) = 2.5;
    const Vec x12 = attitude_state(Vec3::Zero(), rates);
    ASSERT_TRUE(former.form(x12, &level, 1, p));
    const Vec xc = x12.tail(6);
    const Vec expected = base.problem.A * xc - xc;
    EXPECT_LT((p.c - expected).cwiseAbs().maxCoeff(), 1e-14) << axis;
  }
}

// The one-step prediction x_c + B u + c against the nonlinear flow of InnerLoopModel (RK4 with
// fine substeps) from the same state: equal to O(dt^2) -- the error is second order (it falls
// by ~4 when dt halves), not first order, so c carries the whole first-order motion (Euler
// kinematics and gyroscopic term at the current state).
TEST(AttitudeParameters, OneStepPredictionMatchesTheNonlinearModelToSecondOrder) {
  const VehicleConfig v = hexarotor();
  const InnerLoopModel model(v.params);
  ProblemConfig c = inner_config();
  std::mt19937_64 rng(5);
  double worst_ratio = INFINITY;
  for (int trial = 0; trial < 60; ++trial) {
    const Vec3 angles(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -3, 3));
    const Vec3 rates(uniform(rng, -5, 5), uniform(rng, -5, 5), uniform(rng, -3, 3));
    const Vec x12 = attitude_state(angles, rates);
    const Vec x6 = x12.tail(6);
    Vec u(3);
    for (Index i = 0; i < 3; ++i) u(i) = uniform(rng, -3, 3);
    double err[2];
    for (int level = 0; level < 2; ++level) {
      c.dt = level == 0 ? 0.01 : 0.005;
      const MpcProblem p = build_problem(c, v.params);
      AttitudeParameters former(p, v.params);
      ASSERT_TRUE(former.valid()) << former.error();
      MpcParameters th = MpcParameters::nominal(p);
      const AttitudeTarget level_target;
      ASSERT_TRUE(former.form(x12, &level_target, 1, th));
      const Vec predicted = x6 + p.B * u + th.c;
      const Vec truth = rk4_step(model, x6, u, c.dt, 200);
      err[level] = (predicted - truth).cwiseAbs().maxCoeff();
      // |f| |Jf| dt^2 / 2 scale: rates up to 5 rad/s give |J| ~ 30 1/s.
      EXPECT_LT(err[level], 500.0 * c.dt * c.dt) << trial;
    }
    worst_ratio = std::min(worst_ratio, err[0] / err[1]);
  }
  EXPECT_GT(worst_ratio, 3.5);  // second order: ~4
}

// With the tilt decomposed at the vehicle's heading, the referenced roll and pitch at the current
// yaw give the target's thrust axis exactly, whatever the yaw error (random cases).
TEST(AttitudeParameters, TiltReferenceKeepsTheTargetThrustAxis) {
  const DatabaseData base = inner_base();
  const MpcProblem& pr = base.problem;
  AttitudeParameters former(pr, base.vehicle);
  MpcParameters p = MpcParameters::nominal(pr);
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int c = 0; c < 200; ++c) {
    const Vec3 angles(0.3 * u(rng), 0.3 * u(rng), 3.0 * u(rng));
    const Vec x12 = attitude_state(angles, Vec3::Zero());
    AttitudeTarget t;
    t.attitude = Vec3(1.0 * u(rng), 1.0 * u(rng), 3.0 * u(rng));
    ASSERT_TRUE(former.form(x12, &t, 1, p));
    const double roll = angles(0) + p.r(0), pitch = angles(1) + p.r(1);
    const Vec3 want = rotation_world_from_body(t.attitude(0), t.attitude(1), t.attitude(2)).col(2);
    const Vec3 got = rotation_world_from_body(roll, pitch, angles(2)).col(2);
    EXPECT_LT((want - got).norm(), 1e-12) << c;
  }
}

TEST(AttitudeParameters, ReferencesFeedforwardAndBounds) {
  const DatabaseData base = inner_base();
  const MpcProblem& pr = base.problem;
  const int N = pr.N;
  AttitudeParameterOptions raw;
  raw.tilt_at_current_yaw = false;  // the targets' Euler angles as given
  AttitudeParameters former(pr, base.vehicle, raw);
  MpcParameters p = MpcParameters::nominal(pr);
  // The current yaw near +pi, the targets' yaw sweeping through +-pi as atan2 reports it.
  const Vec3 angles(0.1, -0.2, 3.1), rates(0.3, -0.4, 1.0);
  const Vec x12 = attitude_state(angles, rates);
  std::vector<AttitudeTarget> targets(6);
  for (int j = 0; j < 6; ++j) {
    AttitudeTarget& t = targets[static_cast<std::size_t>(j)];
    const double yaw = 3.05 + 0.04 * j;  // continuous
    t.attitude = Vec3(0.2 + 0.01 * j, -0.1, std::remainder(yaw, 2 * kPi));
    t.body_rates = Vec3(0.1 * j, 0.0, 1.0);
    t.torque = Vec3(0.5 + j, -0.2, 0.01 * j);
  }
  ASSERT_TRUE(former.form(x12, targets.data(), 6, p));
  for (int k = 1; k <= N; ++k) {
    const AttitudeTarget& t = targets[static_cast<std::size_t>(std::min(k, 5))];
    const double yaw = 3.05 + 0.04 * std::min(k, 5);
    const auto rk = p.r.segment<6>(6 * (k - 1));
    EXPECT_NEAR(rk(0), t.attitude(0) - angles(0), 1e-15);
    EXPECT_NEAR(rk(1), t.attitude(1) - angles(1), 1e-15);
    EXPECT_NEAR(rk(2), yaw - angles(2), 1e-12) << k;  // no 2 pi jump
    EXPECT_LT((rk.tail<3>() - (t.body_rates - rates)).norm(), 1e-15);
  }
  for (int k = 0; k < N; ++k)
    EXPECT_EQ(Vec3(p.uref.segment<3>(3 * k)),
              targets[static_cast<std::size_t>(std::min(k, 5))].torque);
  // The first step's offset is wrapped: a target yaw of -3.1 from a yaw of +3.1.
  AttitudeTarget one;
  one.attitude = Vec3(0, 0, -3.1);
  ASSERT_TRUE(former.form(x12, &one, 1, p));
  EXPECT_NEAR(p.r(2), 2 * kPi - 6.2, 1e-12);
  // Bounds in deviation coordinates: row 0 of x_1 is roll <= 1.3, row 1 roll >= -1.3.
  Vec expected(pr.state_constraint_count());
  pr.deviation_state_bounds(x12.tail(6), expected);
  EXPECT_EQ(p.gx, expected);
  EXPECT_NEAR(p.gx(0), 1.3 - angles(0), 1e-15);
  EXPECT_EQ(p.gu, pr.stacked_gu());
  // Without input feedforward and rate references.
  AttitudeParameterOptions off;
  off.input_feedforward = false;
  off.rate_reference = false;
  AttitudeParameters plain(pr, base.vehicle, off);
  ASSERT_TRUE(plain.form(x12, targets.data(), 6, p));
  EXPECT_EQ(p.uref.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT((p.r.segment<3>(3) + rates).norm(), 1e-15);
  // The 6-state form gives the same parameters.
  MpcParameters q = MpcParameters::nominal(pr);
  ASSERT_TRUE(plain.form(x12.tail(6), targets.data(), 6, q));
  EXPECT_EQ(p.r, q.r);
  EXPECT_EQ(p.c, q.c);
  // Rejections.
  EXPECT_FALSE(former.form(Vec::Zero(5), &one, 1, p));
  EXPECT_FALSE(former.form(x12, nullptr, 1, p));
  EXPECT_FALSE(former.form(x12, &one, 0, p));
  Vec bad = x12;
  bad(7) = NAN;
  EXPECT_FALSE(former.form(bad, &one, 1, p));
  // A problem of another model or vehicle is refused.
  const MpcProblem outer = build_problem(
      load_problem_config(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml"), base.vehicle);
  EXPECT_FALSE(AttitudeParameters(outer, base.vehicle).valid());
  VehicleParams heavy = base.vehicle;
  heavy.inertia *= 2.0;
  const AttitudeParameters wrong(pr, heavy);
  EXPECT_FALSE(wrong.valid());
  EXPECT_NE(std::string(wrong.error()).find("inertia"), std::string::npos);
}

// --- exact mode against Ipopt ---------------------------------------------------------------

std::vector<AttitudeTarget> random_targets(std::mt19937_64& rng, int count) {
  std::vector<AttitudeTarget> t(static_cast<std::size_t>(count));
  const Vec3 a0(uniform(rng, -1.5, 1.5), uniform(rng, -1.5, 1.5), uniform(rng, -3, 3));
  const Vec3 slope(uniform(rng, -3, 3), uniform(rng, -3, 3), uniform(rng, -1, 1));
  const Vec3 w(uniform(rng, -3, 3), uniform(rng, -3, 3), uniform(rng, -1, 1));
  for (int j = 0; j < count; ++j) {
    AttitudeTarget& x = t[static_cast<std::size_t>(j)];
    x.attitude = a0 + 0.01 * j * slope;
    x.body_rates = w;
    x.torque = Vec3(uniform(rng, -2, 2), uniform(rng, -2, 2), uniform(rng, -0.1, 0.1));
  }
  return t;
}

TEST(AttitudeMpc, ExactModeFirstTorqueEqualsIpopt) {
  const DatabaseData base = inner_base();
  AttitudeMpcOptions o;
  o.record = false;
  AttitudeMpcController ctrl(base, o);
  const CondensedMpc mpc(base.problem);
  const int N = base.problem.N;
  std::mt19937_64 rng(6);
  Vec h(mpc.n()), gamma(mpc.m());
  int compared = 0, with_active = 0;
  for (int trial = 0; trial < test::trials(16); ++trial) {
    const Vec x =
        attitude_state(Vec3(uniform(rng, -1, 1), uniform(rng, -1, 1), uniform(rng, -3, 3)),
                       Vec3(uniform(rng, -4, 4), uniform(rng, -4, 4), uniform(rng, -2, 2)));
    const std::vector<AttitudeTarget> targets = random_targets(rng, N + 1);
    AttitudeReference ref;
    ref.horizon = targets.data();
    ref.horizon_size = N + 1;
    ref.horizon_dt = base.problem.dt;
    const Vec3 tau = ctrl.torque(x, ref);  // warm-started from an unrelated previous tick
    if (ctrl.last_status() != QpStatus::kOptimal) continue;
    mpc.linear_term(ctrl.last_parameters(), h);
    mpc.bounds(ctrl.last_parameters(), gamma);
    const IpoptQpResult r = solve_qp_ipopt(mpc.H(), h, mpc.Gamma(), gamma);
    ASSERT_TRUE(r.converged) << r.message;
    EXPECT_LT((tau - r.u.head<3>()).cwiseAbs().maxCoeff(), 1e-6) << trial;
    ++compared;
    with_active += ctrl.last_active_set().size > 0;
  }
  EXPECT_GE(compared, test::trials(16) * 9 / 10);
  EXPECT_GE(with_active, compared * 3 / 4);  // the constraints matter in these cases
  EXPECT_EQ(ctrl.counters().ticks, test::trials(16));
}

// --- the reference horizon from the outer plan ---------------------------------------------

// Asks for a horizon and records what the simulator hands it; flies the exploration's PD.
class HorizonProbe final : public AttitudeController {
 public:
  HorizonProbe(const VehicleParams& v, int steps, double dt)
      : pd_(v, exploration_gains()), steps_(steps), dt_(dt) {}
  Vec3 torque(ConstVecRef state, const AttitudeReference& reference) override {
    ticks.push_back(reference);
    horizons.emplace_back(reference.horizon, reference.horizon + reference.horizon_size);
    return pd_.torque(state, reference);
  }
  int reference_horizon() const override { return steps_; }
  double reference_step() const override { return dt_; }
  std::vector<AttitudeReference> ticks;
  std::vector<std::vector<AttitudeTarget>> horizons;

 private:
  PdAttitudeController pd_;
  int steps_;
  double dt_;
};

TEST(ReferenceHorizon, ConstantPlanGivesTheFlatnessAttitude) {
  const VehicleConfig v = hexarotor();
  Simulator sim(v, clean_options(1.0));
  auto probe = std::make_shared<HorizonProbe>(v.params, 20, 0.01);
  sim.set_attitude_controller(probe);
  // Along x of the heading frame the simulator's heading construction and flatness's agree:
  // the attitude is exactly flat_feedforward's.
  const Vec3 a(3.0, 0.0, 0.5);
  const double plan[] = {3.0, 0.0, 0.5, 3.0, 0.0, 0.5};
  OuterCommand cmd;
  cmd.acceleration = a;
  cmd.plan = plan;
  cmd.plan_steps = 2;
  cmd.plan_dt = 0.1;
  sim.step_outer(cmd);
  ASSERT_EQ(probe->horizons.size(), 2u);
  FlatOutput flat;
  flat.a = a;
  Feedforward ff;
  flat_feedforward(v.params, flat, ff);
  for (const auto& h : probe->horizons) {
    ASSERT_EQ(h.size(), 21u);
    for (const AttitudeTarget& t : h) {
      EXPECT_LT((t.attitude - ff.attitude).norm(), 1e-12);
      EXPECT_LT(t.body_rates.norm(), 1e-15);
    }
  }
  EXPECT_DOUBLE_EQ(probe->ticks[0].horizon_dt, 0.01);
  // Any direction and heading: thrust axis along a + g e_z, y_d orthogonal to the heading.
  const Vec3 b(-2.0, 4.0, -1.0);
  cmd.acceleration = b;
  cmd.plan_steps = 0;
  cmd.yaw = 0.7;
  cmd.yaw_rate = 0.4;
  sim.step_outer(cmd);
  const Vec3 z = (b + kG * Vec3::UnitZ()).normalized();
  for (std::size_t k = 2; k < 4; ++k) {
    const double s = (static_cast<double>(k) - 2) * 0.005;
    const auto& h = probe->horizons[k];
    for (std::size_t j = 0; j < h.size(); ++j) {
      const Vec3& att = h[j].attitude;
      const Mat3 R = rotation_world_from_body(att(0), att(1), att(2));
      EXPECT_LT((R.col(2) - z).norm(), 1e-12);
      const double yaw = 0.7 + 0.4 * (s + 0.01 * static_cast<double>(j));
      EXPECT_LT(std::abs(R.col(1).dot(Vec3(std::cos(yaw), std::sin(yaw), 0))), 1e-12);
      EXPECT_NEAR(h[j].body_rates.z(), 0.4 * z.z(), 1e-15);  // eq. 2.19 as the PD path has it
    }
  }
}

// The plan sampled in time: entry j of the horizon at tick s (into the outer period) uses plan
// step floor((s + j dt) / plan_dt), the last one past the end.
TEST(ReferenceHorizon, PlanStepChangesAtTheRightInnerStep) {
  const VehicleConfig v = hexarotor();
  Simulator sim(v, clean_options(1.0));
  auto probe = std::make_shared<HorizonProbe>(v.params, 20, 0.01);
  sim.set_attitude_controller(probe);
  // Pitch targets atan(a_x / g) of 0, 0.1, 0.2, 0.3 rad, each held 35 ms (not a multiple of
  // the 5 ms inner period or the 10 ms step).
  const double pitches[] = {0.0, 0.1, 0.2, 0.3};
  double plan[12];
  for (int i = 0; i < 4; ++i) {
    plan[3 * i] = kG * std::tan(pitches[i]);
    plan[3 * i + 1] = plan[3 * i + 2] = 0.0;
  }
  OuterCommand cmd;
  cmd.acceleration = Vec3(plan[0], plan[1], plan[2]);
  cmd.plan = plan;
  cmd.plan_steps = 4;
  cmd.plan_dt = 0.035;
  sim.step_outer(cmd);
  ASSERT_EQ(probe->horizons.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const double s = 0.005 * k;
    const auto& h = probe->horizons[static_cast<std::size_t>(k)];
    int changes = 0;
    for (int j = 0; j <= 20; ++j) {
      const int i = std::min(3, static_cast<int>(std::floor((s + 0.01 * j) / 0.035 + 1e-9)));
      EXPECT_NEAR(h[static_cast<std::size_t>(j)].attitude(1), pitches[i], 1e-12)
          << "tick " << k << " step " << j;
      if (j > 0 && h[static_cast<std::size_t>(j)].attitude(1) !=
                       h[static_cast<std::size_t>(j - 1)].attitude(1))
        ++changes;
    }
    EXPECT_EQ(changes, 3);
  }
  // Tick 0: the first change at j = 4 (40 ms >= 35 ms); tick 1 (5 ms in): at j = 3 (35 ms).
  EXPECT_EQ(probe->horizons[0][3].attitude(1), 0.0);
  EXPECT_GT(probe->horizons[0][4].attitude(1), 0.05);
  EXPECT_EQ(probe->horizons[1][2].attitude(1), 0.0);
  EXPECT_GT(probe->horizons[1][3].attitude(1), 0.05);
  // The report's doubling (each outer output used for two inner steps, by index) would put the
  // first change at step 2 here, where the plan still holds a_0.
}

TEST(ReferenceHorizon, WithoutAPlanTheCurrentReferenceIsHeld) {
  const VehicleConfig v = hexarotor();
  Simulator sim(v, clean_options(1.0));
  auto probe = std::make_shared<HorizonProbe>(v.params, 10, 0.02);
  sim.set_attitude_controller(probe);
  sim.step_outer(Vec3(1.0, -2.0, 0.0), 0.3, 0.5);
  ASSERT_EQ(probe->horizons.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const auto& h = probe->horizons[static_cast<std::size_t>(k)];
    const AttitudeReference& ref = probe->ticks[static_cast<std::size_t>(k)];
    ASSERT_EQ(h.size(), 11u);
    EXPECT_EQ(h[0].attitude, ref.attitude);
    EXPECT_EQ(h[0].body_rates, ref.body_rates);
    EXPECT_EQ(h[0].torque, ref.torque);
    const Mat3 R0 = rotation_world_from_body(h[0].attitude(0), h[0].attitude(1), h[0].attitude(2));
    for (std::size_t j = 1; j < h.size(); ++j) {
      // Same thrust axis, heading advanced by the yaw rate.
      const Vec3& att = h[j].attitude;
      const Mat3 R = rotation_world_from_body(att(0), att(1), att(2));
      EXPECT_LT((R.col(2) - R0.col(2)).norm(), 1e-14);
      const double yaw = 0.3 + 0.5 * (0.005 * k + 0.02 * static_cast<double>(j));
      EXPECT_LT(std::abs(R.col(1).dot(Vec3(std::cos(yaw), std::sin(yaw), 0))), 1e-12);
      EXPECT_EQ(h[j].body_rates, h[0].body_rates);
    }
  }
}

// With attitude_feedforward the body rates and angular acceleration are flatness's (compared
// where the two heading conventions agree), the torque Euler's equation of them.
TEST(ReferenceHorizon, AttitudeFeedforwardFromJerkAndSnap) {
  const VehicleConfig v = hexarotor();
  Simulator sim(v, clean_options(1.0));
  auto probe = std::make_shared<HorizonProbe>(v.params, 5, 0.01);
  sim.set_attitude_controller(probe);
  OuterCommand cmd;
  cmd.acceleration = Vec3(2.0, 0.0, 1.0);
  cmd.jerk = Vec3(3.0, 0.0, -1.0);
  cmd.snap = Vec3(-10.0, 0.0, 4.0);
  cmd.attitude_feedforward = true;
  sim.step_outer(cmd);
  FlatOutput flat;
  flat.a = cmd.acceleration;
  flat.j = cmd.jerk;
  flat.s = cmd.snap;
  Feedforward ff;
  flat_feedforward(v.params, flat, ff);
  ASSERT_GT(ff.body_rates.norm(), 0.1);
  const AttitudeReference& ref = probe->ticks[0];
  EXPECT_LT((ref.attitude - ff.attitude).norm(), 1e-12);
  EXPECT_LT((ref.body_rates - ff.body_rates).norm(), 1e-12);
  EXPECT_LT((ref.angular_acceleration - ff.angular_acceleration).norm(), 1e-12);
  EXPECT_LT((ref.torque - feedforward_torque(v.params, ff)).norm(), 1e-12);
  for (const AttitudeTarget& t : probe->horizons[0])
    EXPECT_LT((t.torque - feedforward_torque(v.params, ff)).norm(), 1e-12);
  // Without it: the yaw rate only (none here), zero torque.
  cmd.attitude_feedforward = false;
  sim.step_outer(cmd);
  EXPECT_EQ(probe->ticks.back().body_rates, Vec3::Zero());
  EXPECT_EQ(probe->ticks.back().torque, Vec3::Zero());
  // Outside the tilt cone the flatness rates (of the unclipped attitude) are not used.
  cmd.attitude_feedforward = true;
  cmd.acceleration = Vec3(40.0, 0.0, 0.0);
  sim.step_outer(cmd);
  EXPECT_EQ(probe->ticks.back().body_rates, Vec3::Zero());
}

// --- closed loop ---------------------------------------------------------------------------

struct StepMetrics {
  double rise = 0;       // s from 10 % to 90 %
  double overshoot = 0;  // fraction of the step
  double final_error = 0;
  double final_roll = 0;
};

StepMetrics pitch_step(std::shared_ptr<AttitudeController> controller, double pitch,
                       double duration) {
  Simulator sim(hexarotor(), clean_options(1.0));
  if (controller) sim.set_attitude_controller(controller);
  const int steps = static_cast<int>(std::lround(duration / sim.outer_period()));
  double t10 = -1, t90 = -1, peak = 0;
  for (int k = 0; k < steps; ++k) {
    sim.step_outer(Vec3(kG * std::tan(pitch), 0, 0), 0.0);
    const double th = sim.state()(7);
    peak = std::max(peak, th);
    if (t10 < 0 && th >= 0.1 * pitch) t10 = sim.time();
    if (t90 < 0 && th >= 0.9 * pitch) t90 = sim.time();
  }
  return {t90 - t10, (peak - pitch) / pitch, std::abs(sim.state()(7) - pitch),
          std::abs(sim.state()(6))};
}

TEST(AttitudeMpcClosedLoop, SmallStepMatchesTheExplorationPd) {
  AttitudeMpcOptions o;
  o.record = false;
  auto mpc = std::make_shared<AttitudeMpcController>(inner_base(), o);
  const StepMetrics m = pitch_step(mpc, 0.02, 0.5);
  const StepMetrics pd = pitch_step(nullptr, 0.02, 0.5);
  EXPECT_EQ(mpc->counters().qp_failures, 0);
  EXPECT_GT(pd.rise, 0.0);
  EXPECT_NEAR(m.rise, pd.rise, 0.25 * pd.rise) << m.rise << " vs PD " << pd.rise;
  EXPECT_LT(m.overshoot, 0.1);
  EXPECT_LT(m.final_error, 1e-4);
  EXPECT_LT(m.final_roll, 1e-9);
}

TEST(AttitudeMpcClosedLoop, LargeStepSettlesUnderTheTorqueBound) {
  AttitudeMpcOptions o;
  o.record = false;
  auto mpc = std::make_shared<AttitudeMpcController>(inner_base(), o);
  const StepMetrics m = pitch_step(mpc, 0.5, 1.0);
  EXPECT_EQ(mpc->counters().qp_failures, 0);
  EXPECT_LT(m.overshoot, 0.05);
  EXPECT_LT(m.final_error, 1e-3);
  // Torque limited: no faster than bang-bang at 36.6 rad/s^2, whose 10-90 % time over 0.5 rad
  // is 2 (sqrt(2 0.25 / 36.6) - sqrt(2 0.05 / 36.6)) = 0.13 s (sampled at the outer period).
  EXPECT_GE(m.rise, 0.12);
  EXPECT_LT(m.rise, 0.25);
}

TEST(AttitudeMpcClosedLoop, RecoversLevelFromATilt) {
  AttitudeMpcOptions o;
  o.record = false;
  auto mpc = std::make_shared<AttitudeMpcController>(inner_base(), o);
  Simulator sim(hexarotor(), clean_options(1.0));
  sim.set_attitude_controller(mpc);
  Vec x = Vec::Zero(12);
  x.segment<3>(6) = Vec3(0.4, -0.3, 0.2);
  x.segment<3>(9) = Vec3(1.0, 0.5, -0.5);
  sim.reset(x);
  for (int k = 0; k < 300; ++k) sim.step_outer(Vec3::Zero(), 0.0);
  EXPECT_LT(sim.state().segment<2>(6).norm(), 1e-3) << sim.state().transpose();
  EXPECT_LT(std::abs(sim.state()(8)), 1e-2);  // yaw is torque-limited to 1 rad/s^2
  EXPECT_LT(sim.state().segment<3>(9).norm(), 1e-2);
}

// Records what a controller returns.
class TorqueRecorder final : public AttitudeController {
 public:
  explicit TorqueRecorder(std::shared_ptr<AttitudeMpcController> inner)
      : inner_(std::move(inner)) {}
  Vec3 torque(ConstVecRef state, const AttitudeReference& reference) override {
    const Vec3 t = inner_->torque(state, reference);
    max_abs = max_abs.cwiseMax(t.cwiseAbs());
    return t;
  }
  void reset(double p) override { inner_->reset(p); }
  int reference_horizon() const override { return inner_->reference_horizon(); }
  double reference_step() const override { return inner_->reference_step(); }
  Vec3 max_abs = Vec3::Zero();

 private:
  std::shared_ptr<AttitudeMpcController> inner_;
};

struct AggressiveResult {
  double max_angle = 0;  // max |roll|, |pitch| of the flight
  double max_ref = 0;    // of the reference
  double max_rate = 0;   // max |wx|, |wy|
  long failures = 0;
  Vec3 max_torque = Vec3::Zero();
};

// Holds each command for 0.6 s, the simulator's tilt limit (1.5 rad) above the MPC's 1.3.
AggressiveResult fly_aggressive(const std::vector<Vec3>& commands) {
  AttitudeMpcOptions o;
  o.record = false;
  auto mpc = std::make_shared<AttitudeMpcController>(inner_base(), o);
  auto rec = std::make_shared<TorqueRecorder>(mpc);
  Simulator sim(hexarotor(), clean_options(1.5));
  sim.set_attitude_controller(rec);
  AggressiveResult r;
  for (const Vec3& a : commands) {
    for (int k = 0; k < 60; ++k) {
      sim.step_outer(a, 0.0);
      r.max_angle = std::max(r.max_angle, sim.state().segment<2>(6).cwiseAbs().maxCoeff());
      r.max_ref =
          std::max(r.max_ref, sim.attitude_reference().attitude.head<2>().cwiseAbs().maxCoeff());
      r.max_rate = std::max(r.max_rate, sim.state().segment<2>(9).cwiseAbs().maxCoeff());
      EXPECT_TRUE(sim.state().allFinite());
    }
  }
  r.failures = mpc->counters().qp_failures;
  r.max_torque = rec->max_abs;
  EXPECT_EQ(mpc->counters().rejected, 0);
  return r;
}

// References that ask for 1.41 rad of roll or pitch (a horizontal 60 m/s^2), with full
// reversals: the tilt, rate and torque bounds hold.
TEST(AttitudeMpcClosedLoop, AggressiveReferenceRespectsTiltRateAndTorqueBounds) {
  const ProblemConfig c = inner_config();
  const AggressiveResult r = fly_aggressive({Vec3(60, 0, 0), Vec3(-60, 0, 0), Vec3::Zero(),
                                             Vec3(0, 60, 0), Vec3(0, -60, 0), Vec3::Zero()});
  EXPECT_GT(r.max_ref, 1.4);     // the reference asks for more than the bound
  EXPECT_GT(r.max_angle, 1.29);  // and the loop goes up to it
  // Stated margins: 1e-3 rad on the tilt, 1e-3 rad/s on the rates. About one axis the model is
  // exact but for the mixer and the zero-order holds (the prediction grid is the control grid),
  // so every tick's QP stays feasible and the bounds hold to the solver's tolerance.
  EXPECT_EQ(r.failures, 0);
  EXPECT_LT(r.max_angle, 1.3 + 1e-3);
  EXPECT_LT(r.max_rate, 4.0 + 1e-3);
  EXPECT_GT(r.max_rate, 3.99);  // the rate bound was active in the reversals
  for (int i = 0; i < 3; ++i) EXPECT_LE(r.max_torque(i), c.input_upper(i) * (1 + 1e-9));
  EXPECT_GT(r.max_torque(0), 0.99 * c.input_upper(0));  // so was the torque bound
}

// Diagonal 1.42 rad tilts. The simulator's heading construction puts them into roll (pitch
// stays near 0.15 rad), where the Euler-rate kinematics couple the body yaw rate into the
// pitch angle (theta' = cos(phi) wy - sin(phi) wz), which the hover model does not predict:
// some ticks' QPs turn infeasible near the bound and the soft fallback flies them. The stated
// margin is 0.05 rad (measured: 0.028).
TEST(AttitudeMpcClosedLoop, DiagonalAggressiveReferenceStaysNearTheTiltBound) {
  const ProblemConfig c = inner_config();
  const AggressiveResult r =
      fly_aggressive({Vec3(45, 45, 0), Vec3::Zero(), Vec3(-45, 45, 0), Vec3(45, -45, 0)});
  EXPECT_GT(r.max_ref, 1.4);
  EXPECT_LT(r.max_angle, 1.3 + 0.05);
  EXPECT_LT(r.max_rate, 4.0 + 0.05);
  for (int i = 0; i < 3; ++i) EXPECT_LE(r.max_torque(i), c.input_upper(i) * (1 + 1e-9));
}

// --- database mode against exact mode ------------------------------------------------------

// Flies the same seeded manoeuvres: steps of the commanded acceleration and yaw, with an outer
// plan (a step ahead) and the attitude feedforward.
void fly_manoeuvres(Simulator& sim, int flights, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (int f = 0; f < flights; ++f) {
    sim.reset(Vec::Zero(12));
    Vec3 a = Vec3::Zero(), next = Vec3::Zero();
    double yaw = 0;
    std::vector<double> plan(30);
    for (int k = 0; k < 150; ++k) {
      if (k % 30 == 0) {
        a = next;
        next = Vec3(uniform(rng, -8, 8), uniform(rng, -8, 8), uniform(rng, -2, 2));
        yaw += uniform(rng, -0.3, 0.3);
      }
      // The outer plan: a until the next change, then `next`.
      for (int i = 0; i < 10; ++i) {
        const Vec3& ai = (k % 30) + i * 10 < 30 ? a : next;
        for (int d = 0; d < 3; ++d) plan[static_cast<std::size_t>(3 * i + d)] = ai(d);
      }
      OuterCommand cmd;
      cmd.acceleration = a;
      cmd.yaw = yaw;
      cmd.plan = plan.data();
      cmd.plan_steps = 10;
      cmd.plan_dt = 0.1;
      cmd.attitude_feedforward = true;
      sim.step_outer(cmd);
    }
  }
}

// Flies the database controller and, on the same inputs, an exact one; compares on hits.
class Shadow final : public AttitudeController {
 public:
  Shadow(std::shared_ptr<AttitudeMpcController> db, std::shared_ptr<AttitudeMpcController> exact)
      : db_(std::move(db)), exact_(std::move(exact)) {}
  Vec3 torque(ConstVecRef state, const AttitudeReference& reference) override {
    const Vec3 t = db_->torque(state, reference);
    const Vec3 e = exact_->torque(state, reference);
    if (db_->last_query().status == QueryStatus::kDatabase &&
        exact_->last_status() == QpStatus::kOptimal) {
      ++compared;
      max_diff = std::max(max_diff, (t - e).cwiseAbs().maxCoeff());
    }
    return t;
  }
  void reset(double p) override {
    db_->reset(p);
    exact_->reset(p);
  }
  int reference_horizon() const override { return db_->reference_horizon(); }
  double reference_step() const override { return db_->reference_step(); }
  long compared = 0;
  double max_diff = 0;

 private:
  std::shared_ptr<AttitudeMpcController> db_, exact_;
};

std::shared_ptr<const Database> record_database(int flights, AttitudeMpcCounters* counters) {
  auto exact = std::make_shared<AttitudeMpcController>(inner_base());
  Simulator sim(hexarotor(), clean_options(1.0));
  sim.set_attitude_controller(exact);
  fly_manoeuvres(sim, flights, 21);
  if (counters) *counters = exact->counters();
  std::string error;
  std::unique_ptr<Database> db = Database::create(exact->experience(), &error);
  EXPECT_TRUE(db) << error;
  return std::shared_ptr<const Database>(std::move(db));
}

TEST(AttitudeMpc, DatabaseModeEqualsExactModeOnHits) {
  AttitudeMpcCounters recorded;
  const int flights = test::trials(8) < 8 ? 2 : 4;
  const std::shared_ptr<const Database> db = record_database(flights, &recorded);
  ASSERT_TRUE(db);
  EXPECT_EQ(recorded.qp_failures, 0);
  EXPECT_EQ(recorded.recorded_ticks, recorded.ticks);
  EXPECT_GT(db->controllers(), 3);
  // Every tick visited one controller per block (roll and pitch share a table).
  long visits = 0;
  for (const ControllerTableData& t : db->data().tables)
    for (const int64_t n : t.visits) visits += n;
  EXPECT_EQ(visits, recorded.ticks * static_cast<long>(db->blocks().blocks.size()));

  auto dbc = std::make_shared<AttitudeMpcController>(db);
  AttitudeMpcOptions o;
  o.record = false;
  auto shadow =
      std::make_shared<Shadow>(dbc, std::make_shared<AttitudeMpcController>(inner_base(), o));
  Simulator sim(hexarotor(), clean_options(1.0));
  sim.set_attitude_controller(shadow);
  fly_manoeuvres(sim, flights, 21);  // the recorded manoeuvres
  const AttitudeMpcCounters seen = dbc->counters();
  // The recorded manoeuvres again: the database answers (nearly) every tick, and Markov order
  // finds the controller of each of the three blocks in under two checks on average.
  EXPECT_GE(seen.hits, 99 * seen.ticks / 100) << seen.hits << " of " << seen.ticks;
  EXPECT_LT(static_cast<double>(seen.candidates) / static_cast<double>(seen.ticks), 6.0);
  fly_manoeuvres(sim, 1, 99);  // and an unseen one: hits and fallbacks
  const AttitudeMpcCounters& c = dbc->counters();
  EXPECT_EQ(c.ticks, c.hits + c.fallbacks + c.rejected);
  EXPECT_GT(c.hits - seen.hits, (c.ticks - seen.ticks) / 2);
  EXPECT_GT(c.fallbacks, 0);
  // On every hit the database's torque is the exact MPC's (independent QP solve) to rounding.
  EXPECT_EQ(shadow->compared, c.hits);
  EXPECT_LT(shadow->max_diff, 1e-12);
}

TEST(AttitudeMpc, ExperienceLogCapacityAndChains) {
  AttitudeMpcOptions o;
  o.record_capacity = 10;
  AttitudeMpcController ctrl(inner_base(), o);
  AttitudeReference ref;
  ref.attitude = Vec3(0.2, -0.1, 0.0);
  const Vec x = attitude_state(Vec3::Zero(), Vec3::Zero());
  for (int k = 0; k < 30; ++k) ctrl.torque(x, ref);
  EXPECT_EQ(ctrl.counters().recorded_ticks, 10);
  EXPECT_EQ(ctrl.counters().dropped_ticks, 20);
  ctrl.flush_experience();
  for (int k = 0; k < 5; ++k) ctrl.torque(x, ref);
  const DatabaseData d = ctrl.experience();
  long visits = 0;
  for (const ControllerTableData& t : d.tables)
    for (const int64_t n : t.visits) visits += n;
  EXPECT_EQ(visits, 15 * 3);  // three blocks: roll, pitch, yaw
  // A state the torques cannot bring inside the rate bound in one step: the QP is infeasible,
  // the soft fallback flies it (finite, inside the torque box).
  const Vec fast = attitude_state(Vec3::Zero(), Vec3(20.0, 0.0, 0.0));
  const Vec3 t = ctrl.torque(fast, ref);
  EXPECT_EQ(ctrl.counters().qp_failures, 1);
  EXPECT_NE(ctrl.last_status(), QpStatus::kOptimal);
  EXPECT_TRUE(t.allFinite());
  EXPECT_LE(std::abs(t(0)), 3.0 + 1e-9);
  EXPECT_LT(t(0), -2.9);  // braking the roll rate as hard as allowed
  // A non-finite estimate is rejected with zero torque.
  Vec bad = x;
  bad(6) = NAN;
  EXPECT_EQ(ctrl.torque(bad, ref), Vec3::Zero());
  EXPECT_EQ(ctrl.counters().rejected, 1);
}

TEST(AttitudeMpc, RejectsOtherModels) {
  DatabaseData outer = database_data(
      hexarotor(), load_problem_config(EPC_SOURCE_DIR "/datasets/problems/outer_loop.yaml"));
  EXPECT_THROW(AttitudeMpcController{outer}, std::invalid_argument);
  EXPECT_THROW(AttitudeMpcController{std::shared_ptr<const Database>()}, std::invalid_argument);
  // The simulator refuses a horizon longer than its storage.
  struct Long : AttitudeController {
    Vec3 torque(ConstVecRef, const AttitudeReference&) override { return Vec3::Zero(); }
    int reference_horizon() const override { return Simulator::kMaxReferenceHorizon + 1; }
    double reference_step() const override { return 0.01; }
  };
  Simulator sim(hexarotor(), SimulatorOptions{});
  EXPECT_THROW(sim.set_attitude_controller(std::make_shared<Long>()), std::invalid_argument);
}

// --- no allocation per tick ----------------------------------------------------------------

TEST(AttitudeMpc, TorqueDoesNotAllocateInEitherMode) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const std::shared_ptr<const Database> db = record_database(1, nullptr);
  auto exact = std::make_shared<AttitudeMpcController>(inner_base());
  auto dbc = std::make_shared<AttitudeMpcController>(db);
  const Vec fast = attitude_state(Vec3::Zero(), Vec3(20.0, 0.0, 0.0));
  const Vec rest = Vec::Zero(12);
  AttitudeReference ref;
  for (const auto& ctrl : {exact, dbc}) {
    Simulator sim(hexarotor(), clean_options(1.0));
    sim.set_attitude_controller(ctrl);
    const double plan[] = {2, 0, 0, -2, 1, 0, 0, 0, 0};
    OuterCommand cmd;
    cmd.acceleration = Vec3(2, 0, 0);
    cmd.plan = plan;
    cmd.plan_steps = 3;
    cmd.plan_dt = 0.1;
    cmd.attitude_feedforward = true;
    cmd.jerk = Vec3(1, 0, 0);
    sim.step_outer(cmd);
    test::AllocationCounter counter;
    for (int k = 0; k < 40; ++k) {
      cmd.yaw = 0.01 * k;
      sim.step_outer(cmd);
    }
    ctrl->torque(fast, ref);  // the fallback path
    ctrl->torque(sim.inner_estimate(), sim.attitude_reference());
    sim.reset(rest);
    EXPECT_EQ(counter.stop(), 0u) << (ctrl == exact ? "exact" : "database");
  }
  EXPECT_GT(exact->counters().recorded_ticks, 80);
  EXPECT_GE(exact->counters().qp_failures, 1);
  EXPECT_GT(dbc->counters().hits, 0);
}

}  // namespace
}  // namespace epc::compiler
