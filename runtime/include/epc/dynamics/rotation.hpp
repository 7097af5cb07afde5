#pragma once
// Attitude kinematics for ZYX (yaw-pitch-roll) Euler angles. World frame: z up.
#include "epc/types.hpp"

namespace epc {

/// World-from-body rotation of eq. 2.3 (ZYX: yaw psi about z_W, then pitch theta about the
/// intermediate y, then roll phi about x_B), R = Rz(psi) Ry(theta) Rx(phi). Angles in rad.
/// Returns a 3 x 3 rotation matrix. Does not allocate.
Mat3 rotation_world_from_body(double phi, double theta, double psi);

/// Matrix W(phi, theta) of eq. 2.9 mapping body rates [wx wy wz] to ZYX Euler angle rates
/// [phi' theta' psi'] (3 x 3). Singular at cos(theta) = 0 (theta = +-pi/2, gimbal lock): the
/// entries grow like 1/cos(theta) and are non-finite there. Does not allocate.
Mat3 euler_rates_from_body_rates(double phi, double theta);

/// Inverse of euler_rates_from_body_rates: Euler angle rates -> body rates (3 x 3). Defined and
/// regular for every angle (it loses rank at cos(theta) = 0). Does not allocate.
Mat3 body_rates_from_euler_rates(double phi, double theta);

/// The angle a [rad] mapped to (-pi, pi] (the same direction, the short way round). Does not
/// allocate.
double wrap_angle(double a);

}  // namespace epc
