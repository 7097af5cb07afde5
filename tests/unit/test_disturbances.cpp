// The simulator's disturbances: the wind field's drag on the rigid body (report eq. 4.12)
// against the analytic drift of a level body, and the time- and distance-varying estimate
// uncertainty (section 3.3.4) against its formula and the sample spread of the estimates.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/estimate_uncertainty.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "support/alloc_counter.hpp"

namespace epc::compiler {
namespace {

VehicleConfig hexarotor() {
  return load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
}

WindConfig uniform_wind(double speed, double heading, double drag) {
  WindConfig w;
  w.heading = heading;
  w.fan_distance = 100.0;  // far upwind: every point of interest is inside the jet's core
  w.v_max = speed;
  w.v_min = speed;
  w.d_c = 200.0;
  w.d_f = 300.0;
  w.noise_std = 0.0;
  w.drag = Vec3::Constant(drag);
  return w;
}

Vec level_at(const Vec3& p, const Vec3& v) {
  Vec x = Vec::Zero(12);
  x.head<3>() = p;
  x.segment<3>(3) = v;
  return x;
}

// A level body under the hover wrench in a uniform wind w: with isotropic linear drag d,
// v' = (d / m)(w - v), so v(t) = w + (v0 - w) e^{-d t / m} and
// p(t) = p0 + w t + (v0 - w)(m / d)(1 - e^{-d t / m}). Drag makes no torque, so the body
// stays level and RK4 at 1 kHz must match the closed form to its truncation error.
TEST(WindDrag, LevelBodyFollowsTheAnalyticFirstOrderLag) {
  const VehicleConfig v = hexarotor();
  SimulatorOptions o;
  o.has_wind = true;
  const double d = 0.6;
  o.wind = uniform_wind(5.0, kPi / 4, d);
  Simulator sim(v, o);
  const Vec3 p0(0.5, -1.0, 2.0), v0(1.0, -0.5, 0.0);
  sim.reset(level_at(p0, v0));
  const Vec3 w = sim.wind_velocity();
  EXPECT_NEAR(w.x(), 5.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(w.y(), 5.0 / std::sqrt(2.0), 1e-12);
  EXPECT_EQ(w.z(), 0.0);
  Wrench hover = Wrench::Zero();
  hover(0) = v.params.mass * v.params.gravity;
  const double dt = 1e-3, T = 3.0;
  for (int i = 0; i < 3000; ++i) sim.step_physics(hover, dt);
  const double m = v.params.mass, e = std::exp(-d * T / m);
  const Vec3 v_expect = w + (v0 - w) * e;
  const Vec3 p_expect = p0 + w * T + (v0 - w) * (m / d) * (1.0 - e);
  EXPECT_LT((sim.state().segment<3>(3) - v_expect).norm(), 1e-9);
  EXPECT_LT((sim.state().head<3>() - p_expect).norm(), 1e-9);
  EXPECT_LT(sim.state().segment<6>(6).norm(), 1e-12);  // still level, no rates
}

// Without wind the body under the same wrench keeps its velocity: the drag term is off.
TEST(WindDrag, NoWindMeansNoDrag) {
  const VehicleConfig v = hexarotor();
  Simulator sim(v, SimulatorOptions{});
  const Vec3 v0(1.0, -0.5, 0.0);
  sim.reset(level_at(Vec3(0, 0, 1), v0));
  EXPECT_EQ(sim.wind_velocity().norm(), 0.0);
  Wrench hover = Wrench::Zero();
  hover(0) = v.params.mass * v.params.gravity;
  for (int i = 0; i < 1000; ++i) sim.step_physics(hover, 1e-3);
  EXPECT_LT((sim.state().segment<3>(3) - v0).norm(), 1e-12);
}

// Hovering under the attitude loop in a steady wind, the closed loop leans into it: the
// position drifts downwind, and the held wind is redrawn with the field's noise, whose stream
// does not touch the estimate noise (same estimates with and without the wind's noise).
TEST(WindDrag, WindNoiseHasItsOwnStream) {
  const VehicleConfig v = hexarotor();
  SimulatorOptions a;
  a.noise.position_std = 0.01;
  a.noise.velocity_std = 0.02;
  a.seed = 3;
  SimulatorOptions b = a;
  b.has_wind = true;
  b.wind = uniform_wind(4.0, 0.3, 0.0);  // zero drag: the wind is drawn but moves nothing
  b.wind.noise_std = 0.5;
  Simulator sa(v, a), sb(v, b);
  sa.reset(level_at(Vec3(0, 0, 1), Vec3::Zero()));
  sb.reset(level_at(Vec3(0, 0, 1), Vec3::Zero()));
  std::vector<double> speeds;
  for (int k = 0; k < 50; ++k) {
    sa.step_outer(Vec3::Zero(), 0.0);
    sb.step_outer(Vec3::Zero(), 0.0);
    EXPECT_EQ(sa.outer_estimate(), sb.outer_estimate());
    speeds.push_back(sb.wind_velocity().norm());
  }
  double spread = 0;
  for (double s : speeds) spread = std::max(spread, std::abs(s - 4.0));
  EXPECT_GT(spread, 0.1);  // the noise is there
}

TEST(WindDrag, StepOuterDoesNotAllocateWithWind) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const VehicleConfig v = hexarotor();
  SimulatorOptions o;
  o.has_wind = true;
  o.wind = uniform_wind(4.0, 0.3, 0.3);
  o.wind.noise_std = 0.2;
  o.uncertainty.time_peak = 3;
  o.uncertainty.time_period = 2;
  Simulator sim(v, o);
  sim.reset(level_at(Vec3(0, 0, 1), Vec3::Zero()));
  sim.step_outer(Vec3::Zero(), 0.0);
  test::AllocationCounter count;
  for (int k = 0; k < 20; ++k) sim.step_outer(Vec3(0.5, 0, 0), 0.0);
  EXPECT_EQ(count.stop(), 0u);
}

TEST(EstimateUncertainty, ScaleFollowsItsFormula) {
  EstimateUncertainty u;
  EXPECT_EQ(u.scale(1.3, Vec3(4, 5, 6)), 1.0);
  u.time_peak = 5;
  u.time_period = 4;
  EXPECT_NEAR(u.scale(0.0, Vec3::Zero()), 1.0, 1e-15);
  EXPECT_NEAR(u.scale(2.0, Vec3::Zero()), 5.0, 1e-12);  // half a period: the peak
  EXPECT_NEAR(u.scale(1.0, Vec3::Zero()), 3.0, 1e-12);  // a quarter: halfway
  EXPECT_NEAR(u.scale(4.0, Vec3::Zero()), 1.0, 1e-12);
  u.region_peak = 4;
  u.region_center = Vec3(0, 2, 1);
  u.region_radius = 0.5;
  // exp(-|p - c|^2 / (2 r^2)) at one radius: exp(-1/2)
  const double at_radius = 1.0 + 3.0 * std::exp(-0.5);
  EXPECT_NEAR(u.scale(0.0, Vec3(0.5, 2, 1)), at_radius, 1e-12);
  EXPECT_NEAR(u.scale(2.0, Vec3(0, 2, 1)), 5.0 * 4.0, 1e-12);  // the factors multiply
  EXPECT_NEAR(u.scale(0.0, Vec3(0, 20, 1)), 1.0, 1e-12);       // far from the region
}

TEST(EstimateUncertainty, ValidateNamesTheField) {
  EstimateUncertainty u;
  EXPECT_EQ(u.validate(), "");
  u.time_peak = 0.5;
  EXPECT_NE(u.validate().find("uncertainty.time_peak"), std::string::npos);
  u.time_peak = 2;
  EXPECT_NE(u.validate().find("uncertainty.time_period"), std::string::npos);
  u.time_period = 1;
  u.region_peak = 3;
  EXPECT_NE(u.validate().find("uncertainty.region_radius"), std::string::npos);
  u.region_radius = 1;
  EXPECT_EQ(u.validate(), "");
  SimulatorOptions o;
  o.uncertainty.region_peak = 2;
  EXPECT_NE(o.validate().find("uncertainty.region_radius"), std::string::npos);
}

// The estimates are drawn with the scaled standard deviation the simulator reports: over many
// periods at a fixed point of the schedule, the sample spread of the errors matches it.
TEST(EstimateUncertainty, EstimateSpreadMatchesTheReportedStd) {
  const VehicleConfig v = hexarotor();
  SimulatorOptions o;
  o.noise.position_std = 0.01;
  o.noise.velocity_std = 0.03;
  o.uncertainty.region_peak = 3;
  o.uncertainty.region_center = Vec3(0, 0, 1);
  o.uncertainty.region_radius = 10.0;  // ~3x everywhere near the hover point
  o.seed = 17;
  Simulator sim(v, o);
  sim.reset(level_at(Vec3(0, 0, 1), Vec3::Zero()));
  const int n = 4000;
  Vec sum2 = Vec::Zero(6), reported = Vec::Zero(6);
  for (int k = 0; k < n; ++k) {
    sim.step_outer(Vec3::Zero(), 0.0);
    const Vec err = sim.outer_estimate() - sim.state().head<6>();
    sum2 += err.array().square().matrix();
    reported += sim.outer_estimate_std().array().square().matrix();
  }
  for (int i = 0; i < 6; ++i) {
    const double sample = std::sqrt(sum2(i) / n), expect = std::sqrt(reported(i) / n);
    // The sample std of n Gaussian draws has relative std 1 / sqrt(2n) = 1.1 %: 5 sigma.
    EXPECT_NEAR(sample / expect, 1.0, 5.0 / std::sqrt(2.0 * n)) << "entry " << i;
    EXPECT_NEAR(expect, (i < 3 ? 0.01 : 0.03) * 3.0, 0.01 * expect);
  }
  // The inner estimate draws with the same factor.
  EXPECT_NEAR(sim.inner_estimate_std()(4), sim.outer_estimate_std()(4),
              0.01 * sim.outer_estimate_std()(4));
}

}  // namespace
}  // namespace epc::compiler
