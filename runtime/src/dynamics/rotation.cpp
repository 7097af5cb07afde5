#include "epc/dynamics/rotation.hpp"

#include <cmath>

namespace epc {

Mat3 rotation_world_from_body(double phi, double theta, double psi) {
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), st = std::sin(theta);
  const double cp = std::cos(psi), sp = std::sin(psi);
  Mat3 R;
  // eq. 2.3
  R << cp * ct, cp * sf * st - cf * sp, cf * cp * st + sf * sp,  //
      ct * sp, cf * cp + sf * sp * st, cf * sp * st - cp * sf,   //
      -st, ct * sf, ct * cf;
  return R;
}

Mat3 euler_rates_from_body_rates(double phi, double theta) {
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), tt = std::tan(theta);
  Mat3 W;
  // eq. 2.9
  W << 1.0, sf * tt, cf * tt,  //
      0.0, cf, -sf,            //
      0.0, sf / ct, cf / ct;
  return W;
}

Mat3 body_rates_from_euler_rates(double phi, double theta) {
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), st = std::sin(theta);
  Mat3 E;
  // omega = phi' e_x + theta' Rx(phi)^T e_y + psi' (Ry(theta) Rx(phi))^T e_z
  E << 1.0, 0.0, -st,    //
      0.0, cf, sf * ct,  //
      0.0, -sf, cf * ct;
  return E;
}

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

}  // namespace epc
