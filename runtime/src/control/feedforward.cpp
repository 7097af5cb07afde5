#include "epc/control/feedforward.hpp"

#include <cmath>

#include <Eigen/Geometry>

#include "epc/dynamics/rotation.hpp"

namespace epc {

namespace {

// The level vehicle at the reference yaw: what a reference with no thrust direction (free fall)
// or no heading leaves to hold. Finite for finite inputs.
void level_feedforward(double mass, double tn, const FlatOutput& ref, Feedforward& out) {
  out.thrust = mass * tn;
  out.attitude = Vec3(0.0, 0.0, ref.yaw);
  out.rotation = rotation_world_from_body(0.0, 0.0, ref.yaw);
  out.body_rates = Vec3(0.0, 0.0, ref.yaw_rate);
  out.angular_acceleration = Vec3(0.0, 0.0, ref.yaw_acc);
  out.euler_rates = Vec3(0.0, 0.0, ref.yaw_rate);
  out.thrust_rate = mass * ref.j.z();
  out.thrust_acc = mass * ref.s.z();
  out.singular = true;
}

}  // namespace

void flat_feedforward(const VehicleParams& vehicle, const FlatOutput& ref,
                      Feedforward& out) noexcept {
  const double m = vehicle.mass;
  // eq. 2.13: F z_B = m (a + g z_W).
  const Vec3 t(ref.a.x(), ref.a.y(), ref.a.z() + vehicle.gravity);
  const double tn = t.norm();
  if (!(tn > kFeedforwardFreeFall)) {
    level_feedforward(m, tn, ref, out);
    return;
  }
  const Vec3 z_b = t / tn;
  const double cy = std::cos(ref.yaw), sy = std::sin(ref.yaw);
  const Vec3 x_c(cy, sy, 0.0);
  const Vec3 y_c(-sy, cy, 0.0);
  // x_B orthogonal to y_C keeps x_B in the vertical plane of heading psi, which is what makes
  // psi the ZYX yaw of R (eq. 2.3); the x_C construction of [4] defines a ZXY yaw instead.
  const Vec3 x_raw = y_c.cross(z_b);
  const double n = x_raw.norm();  // = y_C . y_B = |y_C x z_B|
  if (!(n > kFeedforwardHeading)) {
    level_feedforward(m, tn, ref, out);
    return;
  }
  const Vec3 x_b = x_raw / n;
  const Vec3 y_b = z_b.cross(x_b);
  const double F = m * tn;

  // eq. 2.16: F' = m z_B . j; eq. 2.17: h_w = omega x z_B = z_B'.
  const double F1 = m * z_b.dot(ref.j);
  const Vec3 h_w = (m / F) * (ref.j - z_b.dot(ref.j) * z_b);
  // eq. 2.18.
  const double p = -h_w.dot(y_b);
  const double q = h_w.dot(x_b);
  // Replaces eq. 2.19. Differentiating x_B . y_C = 0 with x_B' = omega x x_B, y_C' = -psi' x_C:
  // r (y_C . y_B) - q (y_C . z_B) = psi' (x_B . x_C).
  const double c2 = y_c.dot(z_b);
  const double c3 = x_b.dot(x_c);
  const double r = (ref.yaw_rate * c3 + q * c2) / n;
  const Vec3 w_world = p * x_b + q * y_b + r * z_b;  // eq. 2.12

  // eq. 2.21: F'' = m (z_B . s + z_B' . j).
  const double F2 = m * (z_b.dot(ref.s) + h_w.dot(ref.j));
  // eq. 2.22: alpha x z_B from m s = F'' z_B + 2 F' z_B' + F (alpha x z_B + omega x (omega x z_B)).
  const Vec3 h_a = (m * ref.s - F2 * z_b - 2.0 * F1 * h_w) / F - w_world.cross(h_w);
  // eq. 2.23. The body components of the world angular acceleration are the derivatives of the
  // body rates (omega x omega = 0), so these are p' and q'.
  const double p1 = -h_a.dot(y_b);
  const double q1 = h_a.dot(x_b);
  // Replaces eq. 2.24: the derivative of the constraint above, solved for r'.
  const Vec3 w_x_yb = p * z_b - r * x_b;  // y_B'
  const Vec3 w_x_xb = r * y_b - q * z_b;  // x_B'
  const double n1 = -ref.yaw_rate * x_c.dot(y_b) + y_c.dot(w_x_yb);
  const double c21 = -ref.yaw_rate * x_c.dot(z_b) + y_c.dot(h_w);
  const double c31 = w_x_xb.dot(x_c);  // + psi' x_B . y_C, which is zero
  const double r1 = (ref.yaw_acc * c3 + ref.yaw_rate * c31 + q1 * c2 + q * c21 - r * n1) / n;

  out.thrust = F;
  out.rotation.col(0) = x_b;
  out.rotation.col(1) = y_b;
  out.rotation.col(2) = z_b;
  // Rz(psi)^T R = Ry(theta) Rx(phi) = [ct st sf st cf; 0 cf -sf; -st ct sf ct cf]: with the yaw
  // fixed to the reference, roll and pitch follow without wrapping the yaw.
  const double m00 = x_c.dot(x_b), m20 = x_b.z();
  const double m11 = y_c.dot(y_b), m12 = y_c.dot(z_b);
  const double phi = std::atan2(-m12, m11);
  const double theta = std::atan2(-m20, m00);
  out.attitude = Vec3(phi, theta, ref.yaw);
  out.body_rates = Vec3(p, q, r);
  out.angular_acceleration = Vec3(p1, q1, r1);
  // eq. 2.9; non-finite at the gimbal lock cos(theta) = 0, like the models.
  out.euler_rates = euler_rates_from_body_rates(phi, theta) * out.body_rates;
  out.thrust_rate = F1;
  out.thrust_acc = F2;
  out.singular = false;
}

Vec3 feedforward_torque(const VehicleParams& vehicle, const Feedforward& ff) noexcept {
  const Vec3& w = ff.body_rates;
  // eq. 2.7-2.8 solved for tau.
  return vehicle.inertia * ff.angular_acceleration + w.cross(vehicle.inertia * w);
}

}  // namespace epc
