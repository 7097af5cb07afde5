#pragma once
// Differential-flatness feedforward (report section 2.2.1, eq. 2.12-2.24): the attitude, thrust,
// body rates and angular acceleration that make the vehicle follow a position reference exactly,
// computed from the reference's acceleration, jerk and snap and its yaw.
//
// Frames as in FullStateModel: world z up, gravity -g e_z, body z_B along the thrust,
// R = Rz(psi) Ry(theta) Rx(phi) world-from-body (eq. 2.3), omega = [p q r] in the body frame.
//
// With t = a + g e_z (eq. 2.13: m a = -m g z_W + F z_B):
//   F = m |t|,  z_B = t / |t|
//   x_B = (y_C x z_B) / |y_C x z_B|,  y_B = z_B x x_B,  y_C = [-sin psi, cos psi, 0]
//   F' = m z_B . j                                                   (eq. 2.16)
//   h_w = omega x z_B = (m / F) (j - (z_B . j) z_B)                  (eq. 2.17)
//   p = -h_w . y_B,  q = h_w . x_B                                   (eq. 2.18)
//   r from the yaw constraint x_B . y_C = 0 (replaces eq. 2.19)
//   F'' = m (z_B . s + h_w . j)                                      (eq. 2.21)
//   h_a = alpha x z_B = (m s - F'' z_B - 2 F' h_w) / F - omega x h_w (eq. 2.22)
//   p' = -h_a . y_B,  q' = h_a . x_B                                 (eq. 2.23)
//   r' from the derivative of the yaw constraint (replaces eq. 2.24)
// The y_C construction keeps x_B in the vertical plane of heading psi, so the ZYX yaw of R is
// exactly psi; see docs/feedforward.md.
#include "epc/dynamics/vehicle.hpp"
#include "epc/types.hpp"

namespace epc {

/// Flat output of the position reference at one instant: world frame, z up.
struct FlatOutput {
  Vec3 a = Vec3::Zero();  ///< acceleration [m/s^2]
  Vec3 j = Vec3::Zero();  ///< jerk [m/s^3]
  Vec3 s = Vec3::Zero();  ///< snap [m/s^4]
  double yaw = 0;         ///< psi [rad]
  double yaw_rate = 0;    ///< psi' [rad/s]
  double yaw_acc = 0;     ///< psi'' [rad/s^2]
};

/// Feedforward state and input derivatives along a flat output.
struct Feedforward {
  double thrust = 0;  ///< total thrust F = m |a + g e_z| [N]
  /// roll, pitch, yaw (ZYX, as FullStateModel) [rad]. The yaw is the reference yaw itself (not
  /// wrapped); |pitch| > pi/2 only when the thrust points below the horizon (a_z < -g).
  Vec3 attitude = Vec3::Zero();
  Mat3 rotation = Mat3::Identity();          ///< body-to-world, equal to R(attitude)
  Vec3 body_rates = Vec3::Zero();            ///< p, q, r [rad/s], body frame
  Vec3 angular_acceleration = Vec3::Zero();  ///< body frame [rad/s^2]
  Vec3 euler_rates = Vec3::Zero();           ///< phi', theta', psi' [rad/s] (eq. 2.9)
  double thrust_rate = 0;                    ///< dF/dt [N/s]
  double thrust_acc = 0;                     ///< d2F/dt2 [N/s^2]
  /// True when the attitude is not defined by the reference: free fall (|a + g e_z| below
  /// kFeedforwardFreeFall) or a thrust axis along y_C (a 90 degree tilt across the heading,
  /// where x_B is undefined). The outputs are then those of a level vehicle at the reference
  /// yaw: attitude (0, 0, psi), rotation Rz(psi), body rates and Euler rates (0, 0, psi'),
  /// angular acceleration (0, 0, psi''), thrust m |a + g e_z|, thrust_rate m j_z,
  /// thrust_acc m s_z. All finite for finite inputs.
  bool singular = false;
};

/// Thrust-direction threshold [m/s^2] on |a + g e_z| below which the reference is free fall.
inline constexpr double kFeedforwardFreeFall = 1e-6;
/// Threshold on |y_C x z_B| (sine of the angle between z_B and y_C) below which the heading is
/// undefined.
inline constexpr double kFeedforwardHeading = 1e-9;

/// Evaluates eq. 2.12-2.24 (corrected) for `ref` with the mass and gravity of `vehicle`; writes
/// every field of `out`. Does not allocate.
void flat_feedforward(const VehicleParams& vehicle, const FlatOutput& ref,
                      Feedforward& out) noexcept;

/// Body torques tau = I omega' + omega x I omega [N m] (Euler's equation, eq. 2.7-2.8) that
/// realize ff.angular_acceleration at ff.body_rates: the inner loop's input feedforward uref.
/// Does not allocate.
Vec3 feedforward_torque(const VehicleParams& vehicle, const Feedforward& ff) noexcept;

}  // namespace epc
