#include "epc/dynamics/inner_loop.hpp"

#include <cmath>

#include <Eigen/Geometry>

#include "epc/dynamics/rotation.hpp"

namespace epc {
namespace {

// [v]x, the matrix with [v]x w = v x w.
Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0.0, -v.z(), v.y(),  //
      v.z(), 0.0, -v.x(),   //
      -v.y(), v.x(), 0.0;
  return S;
}

}  // namespace

InnerLoopModel::InnerLoopModel(const VehicleParams& params)
    : inertia_(params.inertia), inertia_inv_(params.inertia.inverse()) {}

void InnerLoopModel::f(ConstVecRef x, ConstVecRef u, VecRef xdot) const {
  const Vec3 w = x.segment<3>(3);
  const Vec3 tau = u.head<3>();
  xdot.head<3>() = euler_rates_from_body_rates(x(0), x(1)) * w;   // eq. 2.9
  xdot.tail<3>() = inertia_inv_ * (tau - w.cross(inertia_ * w));  // eq. 2.8
}

void InnerLoopModel::jacobians(ConstVecRef x, ConstVecRef /*u*/, MatRef A, MatRef B) const {
  const double phi = x(0), theta = x(1);
  const double wy = x(4), wz = x(5);
  const Vec3 w = x.segment<3>(3);
  const double cf = std::cos(phi), sf = std::sin(phi);
  const double ct = std::cos(theta), st = std::sin(theta), tt = std::tan(theta);
  // Recurring factors of eq. 2.9: a = wy sin(phi) + wz cos(phi) and its phi-derivative b.
  const double a = wy * sf + wz * cf;
  const double b = wy * cf - wz * sf;

  A.setZero();
  B.setZero();
  // d(eq. 2.9)/d(phi, theta); nothing depends on psi (eq. 2.10, attitude rows).
  A(0, 0) = b * tt;
  A(0, 1) = a / (ct * ct);
  A(1, 0) = -a;
  A(2, 0) = b / ct;
  A(2, 1) = a * st / (ct * ct);
  // d(eq. 2.9)/d(omega) = W(phi, theta).
  A.block<3, 3>(0, 3) = euler_rates_from_body_rates(phi, theta);
  // d(omega x I omega)/d(omega) = -[I omega]x + [omega]x I, hence (eq. 2.10, last row)
  // d(omega')/d(omega) = I^-1 ([I omega]x - [omega]x I).
  A.block<3, 3>(3, 3) = inertia_inv_ * (skew(inertia_ * w) - skew(w) * inertia_);
  B.block<3, 3>(3, 0) = inertia_inv_;  // eq. 2.11
}

Vec InnerLoopModel::hover_input() const {
  return Vec::Zero(kNu);
}

}  // namespace epc
