// Differential-flatness feedforward (eq. 2.12-2.24) against finite differences of the attitude
// and thrust that the reference's acceleration and yaw alone define, and against the full-state
// model.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include <Eigen/Geometry>

#include "epc/control/feedforward.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/dynamics/rotation.hpp"
#include "epc/dynamics/vehicle.hpp"
#include "support/alloc_counter.hpp"

namespace epc {
namespace {

double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// A 7th-order polynomial per axis and for the yaw, with derivatives evaluated analytically.
struct PolyReference {
  std::array<std::array<double, 8>, 4> c{};  // x, y, z, yaw

  static PolyReference random(std::mt19937& rng) {
    PolyReference p;
    double factorial = 1.0;
    for (int k = 0; k < 8; ++k) {
      if (k > 0) factorial *= k;
      // Scaled by 1/k! so every derivative up to snap stays of order 1-10 on |t| <= 1.5.
      for (int axis = 0; axis < 3; ++axis) p.c[axis][k] = uniform(rng, -4.0, 4.0) / factorial;
      p.c[3][k] = uniform(rng, -2.0, 2.0) / factorial;
    }
    return p;
  }

  // d-th derivative of channel `ch` at time t.
  double eval(int ch, int d, double t) const {
    double value = 0.0;
    for (int k = 7; k >= d; --k) {
      double falling = 1.0;
      for (int i = 0; i < d; ++i) falling *= k - i;
      value = value * t + c[ch][k] * falling;
    }
    return value;
  }

  FlatOutput at(double t) const {
    FlatOutput ref;
    for (int axis = 0; axis < 3; ++axis) {
      ref.a[axis] = eval(axis, 2, t);
      ref.j[axis] = eval(axis, 3, t);
      ref.s[axis] = eval(axis, 4, t);
    }
    ref.yaw = eval(3, 0, t);
    ref.yaw_rate = eval(3, 1, t);
    ref.yaw_acc = eval(3, 2, t);
    return ref;
  }
};

// Rejects instants near the flatness singularities, where finite differences lose accuracy:
// thrust near free fall, thrust axis near y_C, pitch near the Euler gimbal lock.
bool well_conditioned(const VehicleParams& v, const FlatOutput& ref, const Feedforward& ff) {
  const Vec3 t = ref.a + v.gravity * Vec3::UnitZ();
  const Vec3 y_c(-std::sin(ref.yaw), std::cos(ref.yaw), 0.0);
  return !ff.singular && t.norm() > 2.0 && y_c.cross(t.normalized()).norm() > 0.2 &&
         std::cos(ff.attitude.y()) > 0.2;
}

Vec3 vee(const Mat3& w_hat) {
  // Averages the two copies of each entry of a (numerically) skew-symmetric matrix.
  return 0.5 *
         Vec3(w_hat(2, 1) - w_hat(1, 2), w_hat(0, 2) - w_hat(2, 0), w_hat(1, 0) - w_hat(0, 1));
}

std::string scientific(double x) {
  std::ostringstream os;
  os << std::scientific << x;
  return os.str();
}

double rel_err(double approx, double exact) {
  return std::abs(approx - exact) / std::max(1.0, std::abs(exact));
}

double rel_err(const Vec3& approx, const Vec3& exact) {
  return (approx - exact).norm() / std::max(1.0, exact.norm());
}

TEST(Feedforward, MatchesFiniteDifferencesAlongRandomPolynomials) {
  const VehicleParams v;
  std::mt19937 rng(20240611);
  constexpr double h = 1e-5;
  constexpr double tol = 1e-5;
  int checked = 0;
  double max_tilt = 0, max_rate = 0, max_acc = 0;
  double worst_rates = 0, worst_acc = 0, worst_f1 = 0, worst_f2 = 0, worst_euler = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const PolyReference poly = PolyReference::random(rng);
    const double t = uniform(rng, -1.5, 1.5);
    Feedforward ff, lo, hi;
    flat_feedforward(v, poly.at(t), ff);
    flat_feedforward(v, poly.at(t - h), lo);
    flat_feedforward(v, poly.at(t + h), hi);
    if (!well_conditioned(v, poly.at(t), ff) || !well_conditioned(v, poly.at(t - h), lo) ||
        !well_conditioned(v, poly.at(t + h), hi))
      continue;
    ++checked;
    max_tilt = std::max(max_tilt, std::acos(ff.rotation(2, 2)));
    max_rate = std::max(max_rate, ff.body_rates.norm());
    max_acc = std::max(max_acc, ff.angular_acceleration.norm());
    // Body rates: omega^ = R' dR/dt.
    const Vec3 w_fd = vee(ff.rotation.transpose() * (hi.rotation - lo.rotation) / (2 * h));
    const Vec3 alpha_fd = (hi.body_rates - lo.body_rates) / (2 * h);
    const double f1_fd = (hi.thrust - lo.thrust) / (2 * h);
    const double f2_fd = (hi.thrust_rate - lo.thrust_rate) / (2 * h);
    const Vec3 euler_fd = (hi.attitude - lo.attitude) / (2 * h);
    worst_rates = std::max(worst_rates, rel_err(w_fd, ff.body_rates));
    worst_acc = std::max(worst_acc, rel_err(alpha_fd, ff.angular_acceleration));
    worst_f1 = std::max(worst_f1, rel_err(f1_fd, ff.thrust_rate) / std::max(1.0, ff.thrust));
    worst_f2 = std::max(worst_f2, rel_err(f2_fd, ff.thrust_acc) / std::max(1.0, ff.thrust));
    worst_euler = std::max(worst_euler, rel_err(euler_fd, ff.euler_rates));
    EXPECT_LT(rel_err(w_fd, ff.body_rates), tol) << "trial " << trial;
    EXPECT_LT(rel_err(alpha_fd, ff.angular_acceleration), tol) << "trial " << trial;
    EXPECT_LT(rel_err(f1_fd, ff.thrust_rate), tol) << "trial " << trial;
    EXPECT_LT(rel_err(f2_fd, ff.thrust_acc), tol) << "trial " << trial;
    EXPECT_LT(rel_err(euler_fd, ff.euler_rates), tol) << "trial " << trial;
    EXPECT_NEAR(ff.euler_rates.z(), poly.at(t).yaw_rate,
                1e-9 * std::max(1.0, ff.euler_rates.norm()));
  }
  // Most samples must be usable, or the test would check nothing.
  EXPECT_GE(checked, 150);
  RecordProperty("checked", checked);
  // The samples cover large tilts and rates, not only near-hover.
  EXPECT_GT(max_tilt, 0.5);
  EXPECT_GT(max_rate, 1.0);
  RecordProperty("max_tilt", scientific(max_tilt));
  RecordProperty("max_body_rate", scientific(max_rate));
  RecordProperty("max_angular_acceleration", scientific(max_acc));
  RecordProperty("worst_body_rates", scientific(worst_rates));
  RecordProperty("worst_angular_acceleration", scientific(worst_acc));
  RecordProperty("worst_thrust_rate", scientific(worst_f1));
  RecordProperty("worst_thrust_acc", scientific(worst_f2));
  RecordProperty("worst_euler_rates", scientific(worst_euler));
}

TEST(Feedforward, RotationIsTheAttitudeAndTheThrustIsTheAcceleration) {
  const VehicleParams v;
  const FullStateModel model(v);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const PolyReference poly = PolyReference::random(rng);
    const FlatOutput ref = poly.at(uniform(rng, -1.5, 1.5));
    Feedforward ff;
    flat_feedforward(v, ref, ff);
    if (ff.singular) continue;
    const Mat3& R = ff.rotation;
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    const Mat3 R_att = rotation_world_from_body(ff.attitude.x(), ff.attitude.y(), ff.attitude.z());
    EXPECT_LT((R_att - R).norm(), 1e-12) << "trial " << trial;
    EXPECT_EQ(ff.attitude.z(), ref.yaw);
    EXPECT_NEAR(ff.thrust, v.mass * (ref.a + v.gravity * Vec3::UnitZ()).norm(), 1e-12 * ff.thrust);

    // The model driven by (F, feedforward torque) at the feedforward state reproduces the
    // reference acceleration (eq. 2.4), the Euler rates (eq. 2.9) and the angular acceleration
    // (eq. 2.7-2.8).
    Eigen::Matrix<double, 12, 1> x = Eigen::Matrix<double, 12, 1>::Zero();
    x.segment<3>(6) = ff.attitude;
    x.segment<3>(9) = ff.body_rates;
    Eigen::Matrix<double, 4, 1> u;
    u << ff.thrust, feedforward_torque(v, ff);
    Vec xdot(12);
    model.f(x, u, xdot);
    EXPECT_LT(rel_err(Vec3(xdot.segment<3>(3)), ref.a), 1e-12) << "trial " << trial;
    if (std::cos(ff.attitude.y()) > 0.2) {
      EXPECT_LT(rel_err(Vec3(xdot.segment<3>(6)), ff.euler_rates), 1e-12) << "trial " << trial;
    }
    EXPECT_LT(rel_err(Vec3(xdot.segment<3>(9)), ff.angular_acceleration), 1e-12)
        << "trial " << trial;
  }
}

TEST(Feedforward, HoverIsLevelAtTheReferenceYaw) {
  const VehicleParams v;
  FlatOutput ref;
  ref.yaw = 0.7;
  Feedforward ff;
  flat_feedforward(v, ref, ff);
  EXPECT_FALSE(ff.singular);
  EXPECT_LT((ff.attitude - Vec3(0.0, 0.0, 0.7)).norm(), 1e-15);
  EXPECT_NEAR(ff.thrust, v.mass * v.gravity, 1e-12);
  EXPECT_EQ(ff.body_rates.norm(), 0.0);
  EXPECT_EQ(ff.angular_acceleration.norm(), 0.0);
  EXPECT_EQ(ff.euler_rates.norm(), 0.0);
  EXPECT_EQ(ff.thrust_rate, 0.0);
  EXPECT_EQ(ff.thrust_acc, 0.0);
  EXPECT_EQ(feedforward_torque(v, ff).norm(), 0.0);

  // Spinning in place: a pure yaw rate and acceleration about z_B = z_W.
  ref.yaw_rate = 1.5;
  ref.yaw_acc = -0.4;
  flat_feedforward(v, ref, ff);
  EXPECT_LT((ff.body_rates - Vec3(0.0, 0.0, 1.5)).norm(), 1e-15);
  EXPECT_LT((ff.angular_acceleration - Vec3(0.0, 0.0, -0.4)).norm(), 1e-15);
  EXPECT_LT((ff.euler_rates - Vec3(0.0, 0.0, 1.5)).norm(), 1e-15);
}

bool all_finite(const Feedforward& ff) {
  return std::isfinite(ff.thrust) && ff.attitude.allFinite() && ff.rotation.allFinite() &&
         ff.body_rates.allFinite() && ff.angular_acceleration.allFinite() &&
         ff.euler_rates.allFinite() && std::isfinite(ff.thrust_rate) &&
         std::isfinite(ff.thrust_acc);
}

TEST(Feedforward, SingularReferencesGiveTheLevelVehicle) {
  const VehicleParams v;
  FlatOutput ref;
  ref.j = Vec3(1.0, -2.0, 0.5);
  ref.s = Vec3(-3.0, 0.2, 4.0);
  ref.yaw = -1.1;
  ref.yaw_rate = 0.3;
  ref.yaw_acc = 0.9;

  // Free fall: a = -g e_z leaves the thrust direction undefined.
  ref.a = Vec3(0.0, 0.0, -v.gravity);
  Feedforward ff;
  flat_feedforward(v, ref, ff);
  EXPECT_TRUE(ff.singular);
  EXPECT_TRUE(all_finite(ff));
  EXPECT_LT((ff.attitude - Vec3(0.0, 0.0, ref.yaw)).norm(), 1e-15);
  EXPECT_LT((ff.rotation - rotation_world_from_body(0.0, 0.0, ref.yaw)).norm(), 1e-15);
  EXPECT_EQ(ff.thrust, 0.0);
  EXPECT_LT((ff.body_rates - Vec3(0.0, 0.0, ref.yaw_rate)).norm(), 1e-15);
  EXPECT_LT((ff.angular_acceleration - Vec3(0.0, 0.0, ref.yaw_acc)).norm(), 1e-15);
  EXPECT_NEAR(ff.thrust_rate, v.mass * ref.j.z(), 1e-12);
  EXPECT_NEAR(ff.thrust_acc, v.mass * ref.s.z(), 1e-12);
  EXPECT_TRUE(feedforward_torque(v, ff).allFinite());

  // Thrust along y_C = [-sin psi, cos psi, 0]: a 90 degree roll, the heading of x_B undefined.
  const Vec3 y_c(-std::sin(ref.yaw), std::cos(ref.yaw), 0.0);
  ref.a = 6.0 * y_c - v.gravity * Vec3::UnitZ();
  flat_feedforward(v, ref, ff);
  EXPECT_TRUE(ff.singular);
  EXPECT_TRUE(all_finite(ff));
  EXPECT_NEAR(ff.thrust, 6.0 * v.mass, 1e-12);

  // Just above the free-fall threshold every output is still finite.
  ref.a = Vec3(0.0, 0.0, -v.gravity + 1e-5);
  flat_feedforward(v, ref, ff);
  EXPECT_FALSE(ff.singular);
  EXPECT_TRUE(all_finite(ff));
}

// Errata of the report, shown numerically: the x_C construction of [4] does not give a ZYX yaw
// of psi, and eq. 2.19 (r = psi' z_W . z_B) is not the body yaw rate.
TEST(Feedforward, ReportYawFormsAreNotZyx) {
  const VehicleParams v;
  FlatOutput ref;
  ref.a = Vec3(3.0, 4.0, 1.0);
  ref.j = Vec3(10.0, -10.0, 3.0);
  ref.yaw = 0.5;
  ref.yaw_rate = 0.8;
  Feedforward ff;
  flat_feedforward(v, ref, ff);
  ASSERT_FALSE(ff.singular);

  const Vec3 z_b = ff.rotation.col(2);
  const Vec3 x_c(std::cos(ref.yaw), std::sin(ref.yaw), 0.0);
  const Vec3 y_b = z_b.cross(x_c).normalized();
  const Vec3 x_b = y_b.cross(z_b);
  const double zyx_yaw_of_xc = std::atan2(x_b.y(), x_b.x());
  EXPECT_GT(std::abs(zyx_yaw_of_xc - ref.yaw), 1e-2);
  EXPECT_NEAR(std::atan2(ff.rotation(1, 0), ff.rotation(0, 0)), ref.yaw, 1e-14);

  // The body rates are checked against finite differences above.
  const double r_eq_2_19 = ref.yaw_rate * z_b.z();
  EXPECT_GT(std::abs(ff.body_rates.z() - r_eq_2_19), 1e-2);
}

TEST(Feedforward, EvaluationDoesNotAllocate) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const VehicleParams v;
  std::mt19937 rng(11);
  const PolyReference poly = PolyReference::random(rng);
  std::array<FlatOutput, 16> refs;
  for (std::size_t i = 0; i < refs.size(); ++i)
    refs[i] = poly.at(-1.5 + 0.2 * static_cast<double>(i));
  refs[0].a = Vec3(0.0, 0.0, -v.gravity);  // the singular branch too
  Feedforward ff;
  Vec3 tau_sum = Vec3::Zero();
  epc::test::AllocationCounter c;
  for (const FlatOutput& ref : refs) {
    flat_feedforward(v, ref, ff);
    tau_sum += feedforward_torque(v, ff);
  }
  EXPECT_EQ(c.stop(), 0u);
  EXPECT_TRUE(tau_sum.allFinite());
}

}  // namespace
}  // namespace epc
