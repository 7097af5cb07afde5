#include "epc/compiler/sim/attitude_controller.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "epc/dynamics/rotation.hpp"

namespace epc::compiler {
namespace {

// vee of a skew-symmetric matrix: the vector v with [v]x = S.
Vec3 vee(const Mat3& S) {
  return Vec3(S(2, 1), S(0, 2), S(1, 0));
}

}  // namespace

std::string validate_gains(const AttitudeGains& gains) {
  const char* axes[] = {"x (roll)", "y (pitch)", "z (yaw)"};
  for (int i = 0; i < 3; ++i) {
    if (!(std::isfinite(gains.kp(i)) && gains.kp(i) > 0))
      return std::string("attitude gain kp ") + axes[i] + " must be finite and positive";
    if (!(std::isfinite(gains.kd(i)) && gains.kd(i) > 0))
      return std::string("attitude gain kd ") + axes[i] + " must be finite and positive";
  }
  return {};
}

PdAttitudeController::PdAttitudeController(const VehicleParams& vehicle, const AttitudeGains& gains)
    : inertia_(vehicle.inertia), gains_(gains) {
  const std::string err = validate_gains(gains);
  if (!err.empty()) throw std::invalid_argument(err);
}

Vec3 PdAttitudeController::torque(ConstVecRef state, const AttitudeReference& reference) {
  const Mat3 R = rotation_world_from_body(state(6), state(7), state(8));
  const Mat3 Rd =
      rotation_world_from_body(reference.attitude(0), reference.attitude(1), reference.attitude(2));
  const Vec3 w = state.segment<3>(9);
  const Mat3 RtRd = R.transpose() * Rd;  // desired frame seen from the body frame
  const Vec3 e_R = 0.5 * vee(RtRd.transpose() - RtRd);
  const Vec3 wd_body = RtRd * reference.body_rates;
  const Vec3 e_w = w - wd_body;
  const Vec3 alpha = -gains_.kp.cwiseProduct(e_R) - gains_.kd.cwiseProduct(e_w) +
                     RtRd * reference.angular_acceleration - w.cross(wd_body);
  return inertia_ * alpha + w.cross(inertia_ * w);  // eq. 2.8 solved for tau
}

}  // namespace epc::compiler
