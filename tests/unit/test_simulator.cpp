// Closed-loop simulator: rotor allocation and saturation, the bare rigid body against its
// conservation laws, hover, step response against the double-integrator limit, noise,
// determinism and option checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "epc/compiler/actuators.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/mixer.hpp"
#include "epc/compiler/sim/noise.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/dynamics/rotation.hpp"
#include "support/alloc_counter.hpp"

namespace epc::compiler {
namespace {

VehicleConfig hexarotor() {
  return load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
}

Vec hover_state(double yaw = 0.0) {
  Vec x = Vec::Zero(12);
  x(8) = yaw;
  return x;
}

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// An asymmetric quadrotor-plus-two layout with a raised rotor plane: exercises a pseudo-inverse
// that is not a scaled transpose.
ActuatorConfig irregular_layout() {
  ActuatorConfig a;
  a.rotors = {{Vec3(0.35, 0.2, 0.05), 1},   {Vec3(-0.3, 0.25, 0.05), -1},
              {Vec3(-0.32, -0.2, 0.05), 1}, {Vec3(0.3, -0.28, 0.05), -1},
              {Vec3(0.0, 0.4, 0.0), 1},     {Vec3(0.05, -0.38, 0.0), -1}};
  a.min_thrust = 0.2;
  a.max_thrust = 12.0;
  a.yaw_moment_coefficient = 0.02;
  return a;
}

// The wrench of rotor thrusts summed from first principles: force f e_z at r gives the torque
// r x f e_z, and a rotor spinning counter-clockwise (spin +1) yaws the body clockwise.
Wrench wrench_by_forces(const ActuatorConfig& a, const Vec& thrusts) {
  Wrench w = Wrench::Zero();
  for (std::size_t i = 0; i < a.rotors.size(); ++i) {
    const double f = thrusts(static_cast<Index>(i));
    w(0) += f;
    w.tail<3>() += a.rotors[i].position.cross(Vec3(0, 0, f));
    w(3) -= a.rotors[i].spin * a.yaw_moment_coefficient * f;
  }
  return w;
}

// --- actuators and mixer ---------------------------------------------------------------------

TEST(Actuators, HexarotorDefaultsMatchTheVehicleFile) {
  const VehicleConfig file = hexarotor();
  const VehicleConfig defaults;
  ASSERT_EQ(file.actuators.rotors.size(), 6u);
  ASSERT_EQ(defaults.actuators.rotors.size(), 6u);
  EXPECT_DOUBLE_EQ(file.actuators.max_thrust, defaults.actuators.max_thrust);
  EXPECT_DOUBLE_EQ(file.actuators.min_thrust, defaults.actuators.min_thrust);
  EXPECT_DOUBLE_EQ(file.actuators.yaw_moment_coefficient,
                   defaults.actuators.yaw_moment_coefficient);
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_LT((file.actuators.rotors[i].position - defaults.actuators.rotors[i].position).norm(),
              1e-12);
    EXPECT_EQ(file.actuators.rotors[i].spin, defaults.actuators.rotors[i].spin);
    EXPECT_NEAR(file.actuators.rotors[i].position.norm(), 0.4, 1e-12);
  }
  // "x" configuration: the first arm 30 degrees left of the nose.
  EXPECT_NEAR(file.actuators.rotors[0].position.x(), 0.4 * std::cos(kPi / 6), 1e-12);
  EXPECT_NEAR(file.actuators.rotors[0].position.y(), 0.4 * std::sin(kPi / 6), 1e-12);
  // About twice the hover thrust in all.
  const double total = 6 * file.actuators.max_thrust / file.params.hover_thrust();
  EXPECT_GT(total, 1.9);
  EXPECT_LT(total, 2.2);
  EXPECT_EQ(file.actuators.validate_hover(file.params), "");
}

TEST(Actuators, DefaultThrustLimitsScaleWithWeight) {
  VehicleParams heavy;
  heavy.mass = 2 * 3.86;
  const ActuatorConfig a = default_actuators(heavy);
  EXPECT_NEAR(a.max_thrust, 26.0, 1e-12);
  EXPECT_NEAR(a.min_thrust, 0.8, 1e-12);
  EXPECT_EQ(a.validate_hover(heavy), "");
}

TEST(Actuators, ValidateNamesTheProblem) {
  ActuatorConfig a = default_actuators(VehicleParams{});
  EXPECT_EQ(a.validate(), "");
  ActuatorConfig line = a;  // every rotor on the x axis: no roll torque
  for (Rotor& r : line.rotors) r.position.y() = 0.0;
  EXPECT_NE(line.validate().find("rank"), std::string::npos) << line.validate();
  ActuatorConfig same_spin = a;  // no differential drag: no yaw torque
  for (Rotor& r : same_spin.rotors) r.spin = 1.0;
  EXPECT_NE(same_spin.validate().find("rank"), std::string::npos);
  ActuatorConfig outside = a;  // centre of mass outside the layout
  for (Rotor& r : outside.rotors) r.position.x() += 1.0;
  EXPECT_NE(outside.validate().find("centre of mass"), std::string::npos) << outside.validate();
  ActuatorConfig three = a;
  three.rotors.resize(3);
  EXPECT_NE(three.validate().find("at least 4"), std::string::npos);
  ActuatorConfig limits = a;
  limits.min_thrust = limits.max_thrust;
  EXPECT_NE(limits.validate().find("min_thrust"), std::string::npos);
  ActuatorConfig weak = a;
  weak.max_thrust = 5.0;  // 30 N in all, less than the 37.9 N hover thrust
  EXPECT_EQ(weak.validate(), "");
  EXPECT_NE(weak.validate_hover(VehicleParams{}).find("hover"), std::string::npos);
  EXPECT_THROW(Mixer{three}, std::invalid_argument);
}

TEST(Mixer, AllocationMatchesTheTorqueOfEachRotorsForce) {
  std::mt19937_64 rng(11);
  for (const ActuatorConfig& a : {default_actuators(VehicleParams{}), irregular_layout()}) {
    const Mixer mixer(a);
    const Index n = mixer.rotor_count();
    for (int trial = 0; trial < 50; ++trial) {
      Vec f(n);
      for (Index i = 0; i < n; ++i) f(i) = uniform(rng, 0.0, 12.0);
      EXPECT_LT((mixer.wrench(f) - wrench_by_forces(a, f)).norm(), 1e-12);
    }
    // P is a right inverse: A P = I.
    EXPECT_LT((mixer.allocation() * mixer.pseudo_inverse() - Mat::Identity(4, 4)).norm(), 1e-12);
  }
}

TEST(Mixer, UnsaturatedRoundTripIsExact) {
  std::mt19937_64 rng(12);
  for (const ActuatorConfig& a : {default_actuators(VehicleParams{}), irregular_layout()}) {
    const Mixer mixer(a);
    Vec f(mixer.rotor_count());
    int checked = 0;
    for (int trial = 0; trial < 500; ++trial) {
      const Wrench w(uniform(rng, 20, 50), uniform(rng, -1, 1), uniform(rng, -1, 1),
                     uniform(rng, -0.1, 0.1));
      mixer.allocate(w, f);
      const bool inside = (f.array() > a.min_thrust).all() && (f.array() < a.max_thrust).all();
      if (!inside) continue;
      ++checked;
      ASSERT_FALSE(mixer.mix(w, f));
      const Wrench back = mixer.wrench(f);
      EXPECT_LT((back - w).cwiseAbs().maxCoeff(), 1e-12 * w.norm()) << w.transpose();
    }
    EXPECT_GT(checked, 400);
  }
}

TEST(Mixer, ExcessYawIsReducedFirst) {
  const ActuatorConfig a = default_actuators(VehicleParams{});
  const Mixer mixer(a);
  Vec f(mixer.rotor_count());
  for (const double yaw : {3.0, -3.0}) {
    const Wrench w(37.9, 0.4, -0.3, yaw);
    ASSERT_TRUE(mixer.mix(w, f));
    const Wrench got = mixer.wrench(f);
    EXPECT_NEAR(got(0), w(0), 1e-9);
    EXPECT_NEAR(got(1), w(1), 1e-9);
    EXPECT_NEAR(got(2), w(2), 1e-9);
    EXPECT_GT(got(3) * yaw, 0.0);                // same sign
    EXPECT_LT(std::abs(got(3)), std::abs(yaw));  // reduced
    // As much yaw as fits: some rotor sits on a limit.
    const double slack =
        std::min((f.array() - a.min_thrust).minCoeff(), (a.max_thrust - f.array()).minCoeff());
    EXPECT_LT(slack, 1e-9);
  }
}

TEST(Mixer, ExcessThrustYieldsToRollAndPitch) {
  const ActuatorConfig a = default_actuators(VehicleParams{});
  const Mixer mixer(a);
  Vec f(mixer.rotor_count());
  const Wrench w(200.0, 1.5, -1.0, 0.05);
  ASSERT_TRUE(mixer.mix(w, f));
  const Wrench got = mixer.wrench(f);
  EXPECT_NEAR(got(1), w(1), 1e-9);
  EXPECT_NEAR(got(2), w(2), 1e-9);
  EXPECT_LT(got(0), 6 * a.max_thrust);
  EXPECT_GT(got(0), 60.0);  // most of the 78 N is still used
  EXPECT_NEAR(f.maxCoeff(), a.max_thrust, 1e-9);
  // Too little thrust: raised to what the torques need.
  const Wrench low(0.0, 1.0, 0.0, 0.0);
  ASSERT_TRUE(mixer.mix(low, f));
  EXPECT_NEAR(mixer.wrench(f)(1), 1.0, 1e-9);
  EXPECT_NEAR(f.minCoeff(), a.min_thrust, 1e-9);
}

TEST(Mixer, RandomWrenchesStayWithinLimitsAndKeepDirections) {
  std::mt19937_64 rng(13);
  for (const ActuatorConfig& a : {default_actuators(VehicleParams{}), irregular_layout()}) {
    const Mixer mixer(a);
    Vec f(mixer.rotor_count());
    for (int trial = 0; trial < 3000; ++trial) {
      const Wrench w(uniform(rng, -20, 150), uniform(rng, -30, 30), uniform(rng, -30, 30),
                     uniform(rng, -5, 5));
      mixer.mix(w, f);
      ASSERT_GE(f.minCoeff(), a.min_thrust);
      ASSERT_LE(f.maxCoeff(), a.max_thrust);
      const Wrench got = mixer.wrench(f);
      // Roll/pitch: a non-negative multiple of the command, at most the whole of it.
      const Eigen::Vector2d cmd = w.segment<2>(1), real = got.segment<2>(1);
      const double s = real.dot(cmd) / cmd.squaredNorm();
      EXPECT_GE(s, -1e-9);
      EXPECT_LE(s, 1 + 1e-9);
      EXPECT_LT((real - s * cmd).norm(), 1e-8 * (1 + cmd.norm()));
      // Yaw: a fraction of the command in [0, 1], never reversed.
      EXPECT_GE(got(3) * w(3), -1e-12);
      EXPECT_LE(std::abs(got(3)), std::abs(w(3)) + 1e-9);
    }
  }
}

// --- the bare rigid body -----------------------------------------------------------------------

struct FreeBodyDrift {
  double energy = 0;    // max relative change of 1/2 w' I w
  double momentum = 0;  // max relative change of the world-frame angular momentum R I w
  double max_pitch = 0;
};

// A tumble of an asymmetric body (Ixx != Iyy != Izz) under zero wrench.
FreeBodyDrift tumble(double dt, double duration) {
  VehicleConfig v;
  v.params.inertia = Vec3(0.06, 0.09, 0.14).asDiagonal();
  Simulator sim(v, SimulatorOptions{});
  Vec x = hover_state();
  x.segment<3>(6) = Vec3(0.2, -0.15, 0.4);
  x.segment<3>(9) = Vec3(1.2, -0.9, 7.0);  // spin about the major axis with a strong wobble
  sim.reset(x);
  const Mat3& I = v.params.inertia;
  auto energy = [&](const Vec& s) {
    const Vec3 w = s.segment<3>(9);
    return 0.5 * w.dot(I * w);
  };
  auto momentum = [&](const Vec& s) {
    return Vec3(rotation_world_from_body(s(6), s(7), s(8)) * I * s.segment<3>(9));
  };
  const double e0 = energy(x);
  const Vec3 l0 = momentum(x);
  FreeBodyDrift d;
  const int steps = static_cast<int>(std::lround(duration / dt));
  for (int k = 0; k < steps; ++k) {
    sim.step_physics(Wrench::Zero(), dt);
    d.energy = std::max(d.energy, std::abs(energy(sim.state()) - e0) / e0);
    d.momentum = std::max(d.momentum, (momentum(sim.state()) - l0).norm() / l0.norm());
    d.max_pitch = std::max(d.max_pitch, std::abs(sim.state()(7)));
  }
  return d;
}

TEST(FreeBody, TumbleConservesEnergyAndAngularMomentumToRk4Order) {
  const double w = Vec3(1.2, -0.9, 7.0).norm();  // the tumble's rate scale, rad/s
  const FreeBodyDrift coarse = tumble(4e-3, 5.0);
  const FreeBodyDrift fine = tumble(2e-3, 5.0);
  const FreeBodyDrift physics = tumble(1e-3, 5.0);  // the simulator's own 1 kHz step
  EXPECT_LT(coarse.max_pitch, 0.5);                 // clear of the Euler singularity
  // RK4's global error is O((w dt)^4) over a fixed time; halving the step divides the drift
  // by ~16 (the energy's leading term cancels partly, giving ~20).
  for (const auto& [drift, dt] :
       {std::pair<const FreeBodyDrift&, double>{coarse, 4e-3}, {fine, 2e-3}, {physics, 1e-3}}) {
    EXPECT_LT(drift.energy, 0.01 * std::pow(w * dt, 4)) << dt;
    EXPECT_LT(drift.momentum, 0.5 * std::pow(w * dt, 4)) << dt;
  }
  EXPECT_GT(coarse.energy / fine.energy, 12.0) << coarse.energy << " " << fine.energy;
  EXPECT_LT(coarse.energy / fine.energy, 32.0);
  EXPECT_GT(coarse.momentum / fine.momentum, 12.0) << coarse.momentum << " " << fine.momentum;
  EXPECT_LT(coarse.momentum / fine.momentum, 32.0);
  EXPECT_GT(fine.momentum / physics.momentum, 12.0);
}

TEST(FreeBody, ZeroThrustFallsFreely) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  Vec x = hover_state();
  x.segment<3>(0) = Vec3(1.0, 2.0, 50.0);
  x.segment<3>(3) = Vec3(0.5, -1.0, 3.0);
  x.segment<3>(6) = Vec3(0.3, -0.2, 1.0);
  x.segment<3>(9) = Vec3(0.5, 0.3, -0.4);
  sim.reset(x);
  const double g = sim.vehicle().params.gravity;
  for (int k = 0; k < 3000; ++k) sim.step_physics(Wrench::Zero(), 1e-3);
  const double t = sim.time();
  EXPECT_NEAR(t, 3.0, 1e-12);
  // The translational motion does not depend on the attitude without thrust, and RK4 is exact
  // for the constant-acceleration part (eq. 2.4-2.6 with F = 0).
  EXPECT_NEAR(sim.state()(5), 3.0 - g * t, 1e-11);
  EXPECT_NEAR(sim.state()(2), 50.0 + 3.0 * t - 0.5 * g * t * t, 1e-10);
  EXPECT_NEAR(sim.state()(3), 0.5, 1e-14);
  EXPECT_NEAR(sim.state()(4), -1.0, 1e-14);
  EXPECT_NEAR(sim.state()(0), 1.0 + 0.5 * t, 1e-11);
}

// --- closed loop -----------------------------------------------------------------------------

TEST(Simulator, HoverHolds) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  for (const double yaw : {0.0, 0.7}) {
    sim.reset(hover_state(yaw));
    for (int k = 0; k < 1000; ++k) sim.step_outer(Vec3::Zero(), yaw);
    EXPECT_NEAR(sim.time(), 10.0, 1e-9);
    EXPECT_LT(sim.state().head<3>().norm(), 1e-6) << sim.state().transpose();
    EXPECT_LT(std::abs(sim.state()(8) - yaw), 1e-9);
    EXPECT_EQ(sim.saturated_physics_steps(), 0);
    // Every rotor carries its share of m g.
    EXPECT_NEAR(sim.rotor_thrusts().sum(), sim.vehicle().params.hover_thrust(), 1e-9);
  }
}

TEST(Simulator, RecoversLevelFromATilt) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  Vec x = hover_state();
  x.segment<3>(6) = Vec3(0.4, -0.3, 0.0);
  x.segment<3>(9) = Vec3(1.0, 0.5, -0.5);
  sim.reset(x);
  for (int k = 0; k < 150; ++k) sim.step_outer(Vec3::Zero(), 0.0);
  EXPECT_LT(sim.state().segment<3>(6).norm(), 1e-3) << sim.state().transpose();
  EXPECT_LT(sim.state().segment<3>(9).norm(), 1e-2);
}

TEST(Simulator, TracksAYawReference) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  sim.reset(hover_state());
  for (int k = 0; k < 300; ++k) sim.step_outer(Vec3::Zero(), 0.5);
  EXPECT_NEAR(sim.state()(8), 0.5, 1e-3);
  EXPECT_LT(sim.state().head<3>().norm(), 1e-6);
  // A yaw-rate reference is integrated within the outer period.
  for (int k = 0; k < 200; ++k) sim.step_outer(Vec3::Zero(), 0.5 + 0.2 * 0.01 * k, 0.2);
  EXPECT_NEAR(sim.state()(11), 0.2, 2e-3);
}

// p_x after `duration` s of a constant a_cmd = a e_x from hover, with the roll/pitch gains
// scaled by `stiffness` (natural frequency x stiffness, same damping).
struct StepResult {
  double px = 0, pz = 0, pitch = 0, roll = 0;
};

StepResult step_response(double a, double duration, double stiffness) {
  SimulatorOptions o;
  o.gains.kp.head<2>() *= stiffness * stiffness;
  o.gains.kd.head<2>() *= stiffness;
  Simulator sim(hexarotor(), o);
  sim.reset(hover_state());
  const int steps = static_cast<int>(std::lround(duration / sim.outer_period()));
  for (int k = 0; k < steps; ++k) sim.step_outer(Vec3(a, 0, 0), 0.0);
  EXPECT_EQ(sim.saturated_physics_steps(), 0);
  return {sim.state()(0), sim.state()(2), sim.state()(7), sim.state()(6)};
}

TEST(Simulator, SmallStepApproachesTheDoubleIntegrator) {
  const double a = 0.5, T = 3.0, g = 9.81;
  const double ideal = 0.5 * a * T * T;
  const double zeta = 0.8, omega = 16.0;  // the default roll/pitch gains (AttitudeGains)
  double previous_error = INFINITY;
  for (const double stiffness : {0.5, 1.0, 2.0}) {
    const StepResult r = step_response(a, T, stiffness);
    // The tilt follows its reference as e'' + 2 zeta w e' + w^2 e = 0, and a_x ~ g tan(tilt).
    // Integrating the step response twice, p_x(t) -> a t^2 / 2 - a (tau t - (4 zeta^2 - 1) /
    // w^2) with the lag tau = 2 zeta / w: the vehicle trails the double integrator by an error
    // that halves when w doubles.
    const double w = omega * stiffness;
    const double lag_error = a * (2 * zeta / w * T - (4 * zeta * zeta - 1) / (w * w));
    const double error = ideal - r.px;
    EXPECT_NEAR(error, lag_error, 0.1 * lag_error) << "stiffness " << stiffness;
    EXPECT_LT(error, 0.6 * previous_error);
    previous_error = error;
    // The tilt settles at atan(a / g), nose down (positive pitch tilts thrust towards +x).
    EXPECT_NEAR(r.pitch, std::atan(a / g), 1e-5);
    EXPECT_NEAR(r.roll, 0.0, 1e-9);
    // While the tilt lags, the thrust projected on z_B has a small upward excess, so the
    // vehicle climbs a little (there is no position loop here); it too shrinks with the lag.
    EXPECT_LT(std::abs(r.pz), 0.003 / stiffness);
  }
  EXPECT_LT(previous_error / ideal, 0.05);
  // The relative error shrinks with time (a t^2 / 2 outgrows a tau t).
  const StepResult early = step_response(a, 1.0, 1.0);
  const StepResult late = step_response(a, T, 1.0);
  EXPECT_LT((ideal - late.px) / ideal, 0.5 * (0.5 * a - early.px) / (0.5 * a));
}

TEST(Simulator, HugeCommandKeepsRotorsWithinLimits) {
  SimulatorOptions o;
  Simulator sim(hexarotor(), o);
  const ActuatorConfig& act = sim.vehicle().actuators;
  sim.reset(hover_state());
  const Vec3 commands[] = {Vec3(60, -40, 90), Vec3(-80, 10, -100), Vec3(0, 0, 500)};
  for (const Vec3& a : commands) {
    for (int k = 0; k < 60; ++k) {
      sim.step_outer(a, 2.0 * k);
      ASSERT_GE(sim.rotor_thrusts().minCoeff(), act.min_thrust);
      ASSERT_LE(sim.rotor_thrusts().maxCoeff(), act.max_thrust);
      ASSERT_TRUE(sim.state().allFinite());
      // The asked-for attitude never exceeds the tilt limit.
      const Vec3& ref = sim.attitude_reference().attitude;
      const double tilt = std::acos(std::cos(ref(0)) * std::cos(ref(1)));
      ASSERT_LE(tilt, o.max_tilt + 1e-12);
    }
  }
  EXPECT_GT(sim.saturated_physics_steps(), 0);
  EXPECT_LE(sim.saturated_physics_steps(), static_cast<long>(std::lround(sim.time() * 1000)));
  // Straight up at full power: every rotor at its maximum.
  EXPECT_NEAR(sim.rotor_thrusts().minCoeff(), act.max_thrust, 0.5);
}

// --- noise and determinism --------------------------------------------------------------------

SimulatorOptions noisy(std::uint64_t seed) {
  SimulatorOptions o;
  o.noise.position_std = 0.05;
  o.noise.velocity_std = 0.02;
  o.noise.attitude_std = 0.004;
  o.noise.rate_std = 0.01;
  o.seed = seed;
  return o;
}

// A position loop closed on the noisy outer estimate: the command depends on the noise.
void fly(Simulator& sim, int steps) {
  for (int k = 0; k < steps; ++k) {
    const Vec est = sim.outer_estimate();
    const Vec3 target(1.0, -0.5, 0.5);
    const Vec3 a = 2.0 * (target - est.head<3>()) - 2.5 * est.tail<3>();
    sim.step_outer(a, 0.1);
  }
}

bool bitwise_equal(const Vec& a, const Vec& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

TEST(Simulator, SameSeedSameRunBitwise) {
  Simulator a(hexarotor(), noisy(42)), b(hexarotor(), noisy(42)), c(hexarotor(), noisy(43));
  fly(a, 300);
  fly(b, 300);
  fly(c, 300);
  EXPECT_TRUE(bitwise_equal(a.state(), b.state()));
  EXPECT_TRUE(bitwise_equal(a.outer_estimate(), b.outer_estimate()));
  EXPECT_FALSE(bitwise_equal(a.state(), c.state()));
  EXPECT_GT((a.state() - c.state()).head<3>().norm(), 1e-6);
  // reset restarts the noise stream: the same run again.
  const Vec first = a.state();
  a.reset(Vec::Zero(12));
  fly(a, 300);
  EXPECT_TRUE(bitwise_equal(a.state(), first));
  // And the loop did fly towards its target.
  EXPECT_LT((a.state().head<3>() - Vec3(1.0, -0.5, 0.5)).norm(), 0.2);
}

TEST(Noise, BoxMullerIsStandardNormal) {
  GaussianNoise n(7);
  const int count = 400000;
  double sum = 0, sum2 = 0, sum4 = 0;
  int within_one = 0;
  for (int i = 0; i < count; ++i) {
    const double z = n.standard_normal();
    sum += z;
    sum2 += z * z;
    sum4 += z * z * z * z;
    within_one += std::abs(z) < 1.0;
  }
  const double mean = sum / count, var = sum2 / count - mean * mean;
  EXPECT_NEAR(mean, 0.0, 5.0 / std::sqrt(count));
  EXPECT_NEAR(var, 1.0, 5.0 * std::sqrt(2.0 / count));
  EXPECT_NEAR(sum4 / count, 3.0, 5.0 * std::sqrt(96.0 / count));  // var of z^4 is 105 - 9
  EXPECT_NEAR(static_cast<double>(within_one) / count, 0.682689, 0.005);
  // Reproducible, and zero std consumes nothing.
  GaussianNoise a(3), b(3);
  EXPECT_EQ(a.sample(0.0), 0.0);
  EXPECT_EQ(a.standard_normal(), b.standard_normal());
}

// Records the estimate the inner loop sees against the true state at that instant.
class RecordingController : public AttitudeController {
 public:
  RecordingController(const Simulator& sim, std::shared_ptr<AttitudeController> inner)
      : sim_(sim), inner_(std::move(inner)) {}
  Vec3 torque(ConstVecRef state, const AttitudeReference& reference) override {
    errors.push_back(state - sim_.state());
    return inner_->torque(state, reference);
  }
  void reset(double inner_period) override {
    period = inner_period;
    ++resets;
  }
  std::vector<Vec> errors;
  double period = 0;
  int resets = 0;

 private:
  const Simulator& sim_;
  std::shared_ptr<AttitudeController> inner_;
};

// Sample standard deviation of entries [first, first + 3) over the samples.
double sample_std(const std::vector<Vec>& samples, int first) {
  double sum = 0, sum2 = 0;
  double n = 0;
  for (const Vec& s : samples)
    for (int i = first; i < first + 3; ++i, ++n) {
      sum += s(i);
      sum2 += s(i) * s(i);
    }
  const double mean = sum / n;
  return std::sqrt(sum2 / n - mean * mean);
}

TEST(Simulator, EstimateNoiseHasTheConfiguredStd) {
  const SimulatorOptions o = noisy(5);
  Simulator sim(hexarotor(), o);
  auto recorder = std::make_shared<RecordingController>(
      sim, std::make_shared<PdAttitudeController>(sim.vehicle().params, o.gains));
  sim.set_attitude_controller(recorder);
  EXPECT_EQ(recorder->resets, 1);
  EXPECT_DOUBLE_EQ(recorder->period, 1.0 / 200.0);
  std::vector<Vec> outer;
  for (int k = 0; k < 6000; ++k) {
    outer.push_back(sim.outer_estimate() - sim.state().head<6>());
    sim.step_outer(Vec3::Zero(), 0.0);
  }
  ASSERT_EQ(recorder->errors.size(), 12000u);
  // 18 000 outer and 36 000 inner samples per quantity: the sample std is within ~0.5 % and
  // ~0.4 % (1 / sqrt(2 n)); 3 % is a > 5 sigma margin.
  EXPECT_NEAR(sample_std(outer, 0) / o.noise.position_std, 1.0, 0.03);
  EXPECT_NEAR(sample_std(outer, 3) / o.noise.velocity_std, 1.0, 0.03);
  EXPECT_NEAR(sample_std(recorder->errors, 0) / o.noise.position_std, 1.0, 0.03);
  EXPECT_NEAR(sample_std(recorder->errors, 3) / o.noise.velocity_std, 1.0, 0.03);
  EXPECT_NEAR(sample_std(recorder->errors, 6) / o.noise.attitude_std, 1.0, 0.03);
  EXPECT_NEAR(sample_std(recorder->errors, 9) / o.noise.rate_std, 1.0, 0.03);
  // The same sample repeated until the next outer step.
  EXPECT_TRUE(bitwise_equal(sim.outer_estimate(), sim.outer_estimate()));
  // Without noise the estimate is the state.
  Simulator clean(hexarotor(), SimulatorOptions{});
  clean.step_outer(Vec3(0.3, 0, 0), 0);
  EXPECT_TRUE(bitwise_equal(clean.outer_estimate(), Vec(clean.state().head<6>())));
}

TEST(Simulator, CustomAttitudeControllerReplacesThePd) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  struct Zero : AttitudeController {
    int calls = 0;
    Vec3 torque(ConstVecRef, const AttitudeReference&) override {
      ++calls;
      return Vec3::Zero();
    }
  };
  auto zero = std::make_shared<Zero>();
  sim.set_attitude_controller(zero);
  Vec x = hover_state();
  x(9) = 0.5;  // a roll rate that nothing damps
  sim.reset(x);
  for (int k = 0; k < 10; ++k) sim.step_outer(Vec3::Zero(), 0.0);
  EXPECT_EQ(zero->calls, 20);  // two inner ticks per outer period
  EXPECT_NEAR(sim.state()(6), 0.05, 1e-6);
  sim.set_attitude_controller(nullptr);  // back to the PD
  sim.reset(x);
  for (int k = 0; k < 100; ++k) sim.step_outer(Vec3::Zero(), 0.0);
  EXPECT_EQ(zero->calls, 20);
  EXPECT_LT(std::abs(sim.state()(9)), 1e-2);
}

TEST(Simulator, StepOuterDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  Simulator sim(hexarotor(), noisy(9));
  Vec est(6);
  sim.step_outer(Vec3(0.2, 0, 0), 0.0);
  test::AllocationCounter counter;
  for (int k = 0; k < 50; ++k) {
    sim.outer_estimate(est);
    sim.step_outer(Vec3(-0.5 * est(0), 30.0 * (k % 2), 0), 0.1, 0.2);
  }
  EXPECT_EQ(counter.stop(), 0u);
}

// --- the richer outer command ------------------------------------------------------------------

// step_outer(a, yaw, rate) is step_outer(OuterCommand) with only those three set, bit for bit,
// noise, tilt limit and saturation included.
TEST(Simulator, OuterCommandWithoutExtrasFliesLikeTheThreeArgumentCall) {
  SimulatorOptions o = noisy(17);
  o.max_tilt = 1.0;
  Simulator a(hexarotor(), o), b(hexarotor(), o);
  for (int k = 0; k < 400; ++k) {
    const Vec est = a.outer_estimate();
    Vec3 acc = 2.0 * (Vec3(1.0, -0.5, 0.5) - est.head<3>()) - 2.5 * est.tail<3>();
    if (k % 100 > 80) acc = Vec3(40.0, -30.0, 20.0 * (k % 2));
    const double yaw = 0.2 + 0.004 * k, rate = k > 200 ? 0.4 : 0.0;
    a.step_outer(acc, yaw, rate);
    OuterCommand cmd;
    cmd.acceleration = acc;
    cmd.yaw = yaw;
    cmd.yaw_rate = rate;
    b.step_outer(cmd);
    ASSERT_TRUE(bitwise_equal(a.state(), b.state())) << "outer step " << k;
  }
  EXPECT_TRUE(bitwise_equal(a.rotor_thrusts(), b.rotor_thrusts()));
  EXPECT_EQ(a.saturated_physics_steps(), b.saturated_physics_steps());
  EXPECT_GT(a.saturated_physics_steps(), 0);
  // The PD asks for no horizon: the reference's view holds the current target only.
  EXPECT_EQ(a.attitude_reference().horizon_size, 1);
  EXPECT_EQ(a.attitude_reference().horizon[0].attitude, a.attitude_reference().attitude);
}

// A controller that asks for a reference horizon and flies the PD.
class HorizonPd final : public AttitudeController {
 public:
  HorizonPd(const VehicleParams& v, int steps) : pd_(v, AttitudeGains{}), steps_(steps) {}
  Vec3 torque(ConstVecRef state, const AttitudeReference& reference) override {
    last_size = reference.horizon_size;
    return pd_.torque(state, reference);
  }
  int reference_horizon() const override { return steps_; }
  double reference_step() const override { return 0.005; }
  int last_size = 0;

 private:
  PdAttitudeController pd_;
  int steps_;
};

TEST(Simulator, StepOuterWithPlanAndFeedforwardDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  Simulator sim(hexarotor(), noisy(9));
  auto ctrl = std::make_shared<HorizonPd>(sim.vehicle().params, Simulator::kMaxReferenceHorizon);
  sim.set_attitude_controller(ctrl);
  double plan[3 * 10];
  for (int i = 0; i < 30; ++i) plan[i] = 0.1 * (i % 7) - 0.3;
  OuterCommand cmd;
  cmd.plan = plan;
  cmd.plan_steps = 10;
  cmd.plan_dt = 0.1;
  cmd.attitude_feedforward = true;
  cmd.jerk = Vec3(1.0, -0.5, 0.2);
  cmd.snap = Vec3(-2.0, 1.0, 0.0);
  cmd.yaw_acc = 0.3;
  sim.step_outer(cmd);
  test::AllocationCounter counter;
  for (int k = 0; k < 50; ++k) {
    cmd.acceleration = Vec3(plan[0], plan[1], plan[2]);
    cmd.yaw = 0.01 * k;
    cmd.yaw_rate = 0.2;
    sim.step_outer(cmd);
  }
  EXPECT_EQ(counter.stop(), 0u);
  EXPECT_EQ(ctrl->last_size, Simulator::kMaxReferenceHorizon + 1);
  EXPECT_TRUE(sim.state().allFinite());
}

TEST(Simulator, CopyKeepsItsOwnReferenceHorizon) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  sim.set_attitude_controller(std::make_shared<HorizonPd>(sim.vehicle().params, 8));
  sim.step_outer(Vec3(1.0, 0.5, 0.0), 0.2, 0.3);
  const Simulator copy = sim;
  const AttitudeReference& a = sim.attitude_reference();
  const AttitudeReference& b = copy.attitude_reference();
  ASSERT_EQ(b.horizon_size, 9);
  EXPECT_NE(a.horizon, b.horizon);
  for (int j = 0; j < 9; ++j) EXPECT_EQ(a.horizon[j].attitude, b.horizon[j].attitude);
  sim.step_outer(Vec3(-3.0, 0.0, 0.0), 0.0);  // the copy's view does not follow
  EXPECT_NE(a.horizon[3].attitude, b.horizon[3].attitude);
}

TEST(Simulator, BadOuterCommandsAreRejected) {
  Simulator sim(hexarotor(), SimulatorOptions{});
  OuterCommand cmd;
  cmd.jerk = Vec3(NAN, 0, 0);
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);
  cmd = OuterCommand{};
  cmd.yaw_acc = INFINITY;
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);
  cmd = OuterCommand{};
  cmd.plan_steps = 2;  // no plan
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);
  const double plan[] = {0, 0, 0, 1, NAN, 0};
  cmd.plan = plan;
  cmd.plan_dt = 0.1;
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);  // non-finite entry
  cmd.plan_steps = 1;
  cmd.plan_dt = 0.0;
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);
  cmd.plan_dt = 0.1;
  cmd.plan_steps = -1;
  EXPECT_THROW(sim.step_outer(cmd), std::invalid_argument);
  EXPECT_NEAR(sim.time(), 0.0, 0.0);  // nothing was flown
  cmd.plan_steps = 1;
  sim.step_outer(cmd);
  EXPECT_NEAR(sim.time(), 0.01, 1e-15);
  // A controller whose horizon does not fit the simulator's storage.
  EXPECT_THROW(sim.set_attitude_controller(std::make_shared<HorizonPd>(
                   sim.vehicle().params, Simulator::kMaxReferenceHorizon + 1)),
               std::invalid_argument);
}

// --- options ----------------------------------------------------------------------------------

void expect_bad_options(const SimulatorOptions& o, const std::string& fragment) {
  try {
    Simulator sim(hexarotor(), o);
    ADD_FAILURE() << "accepted options; expected an error about " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(Simulator, BadOptionsAreRejected) {
  SimulatorOptions o;
  o.physics_rate_hz = 500;
  expect_bad_options(o, "physics_rate_hz");
  o = SimulatorOptions{};
  o.physics_rate_hz = 1100;  // 5.5 physics steps per inner period
  expect_bad_options(o, "inner_rate_hz");
  o = SimulatorOptions{};
  o.inner_rate_hz = 250;  // 2.5 inner periods per outer period
  expect_bad_options(o, "outer_rate_hz");
  o = SimulatorOptions{};
  o.outer_rate_hz = 0;
  expect_bad_options(o, "outer_rate_hz");
  o = SimulatorOptions{};
  o.max_tilt = 1.7;
  expect_bad_options(o, "max_tilt");
  o = SimulatorOptions{};
  o.gains.kd(2) = 0;
  expect_bad_options(o, "kd z");
  o = SimulatorOptions{};
  o.noise.rate_std = -0.1;
  expect_bad_options(o, "rate_std");
  // Whole multiples other than the defaults are fine.
  o = SimulatorOptions{};
  o.physics_rate_hz = 2000;
  o.inner_rate_hz = 500;
  o.outer_rate_hz = 50;
  Simulator sim(hexarotor(), o);
  sim.step_outer(Vec3::Zero(), 0);
  EXPECT_NEAR(sim.time(), 0.02, 1e-15);
  EXPECT_THROW(sim.reset(Vec::Zero(6)), std::invalid_argument);
  EXPECT_THROW(sim.step_outer(Vec3(NAN, 0, 0), 0), std::invalid_argument);
}

TEST(Simulator, VehicleThatCannotHoverIsRejected) {
  VehicleConfig v = hexarotor();
  v.actuators.max_thrust = 5.0;
  try {
    Simulator sim(v, SimulatorOptions{});
    ADD_FAILURE() << "a vehicle with 30 N of thrust for 37.9 N of weight was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("hover"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace epc::compiler
