#include "epc/dynamics/full_state.hpp"

#include <cmath>

#include "epc/dynamics/rotation.hpp"

namespace epc {

FullStateModel::FullStateModel(const VehicleParams& params)
    : mass_(params.mass), gravity_(params.gravity), attitude_(params) {}

void FullStateModel::f(ConstVecRef x, ConstVecRef u, VecRef xdot) const {
  const double thrust = u(0);
  xdot.head<3>() = x.segment<3>(3);  // eq. 2.5
  // eq. 2.4 / 2.6: m v' = -m g e_z + R [0 0 F]^T, i.e. the third column of R scaled by F / m.
  xdot.segment<3>(3) = (thrust / mass_) * rotation_world_from_body(x(6), x(7), x(8)).col(2);
  xdot(5) -= gravity_;
  // Attitude and body rates, eq. 2.8-2.9: identical to the attitude-loop model.
  attitude_.f(x.segment<6>(6), u.segment<3>(1), xdot.segment<6>(6));
}

void FullStateModel::jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const {
  const double k = u(0) / mass_;
  const double cf = std::cos(x(6)), sf = std::sin(x(6));
  const double ct = std::cos(x(7)), st = std::sin(x(7));
  const double cp = std::cos(x(8)), sp = std::sin(x(8));

  A.setZero();
  B.setZero();
  A.block<3, 3>(0, 3).setIdentity();  // eq. 2.5

  // Partials of v' = (F/m) R e_z (eq. 2.10, velocity rows).
  A(3, 6) = k * (cf * sp - cp * sf * st);
  A(3, 7) = k * (cf * cp * ct);
  A(3, 8) = k * (cp * sf - cf * sp * st);
  A(4, 6) = k * (-cf * cp - sf * sp * st);
  A(4, 7) = k * (cf * ct * sp);
  A(4, 8) = k * (sf * sp + cf * cp * st);
  A(5, 6) = -k * ct * sf;
  A(5, 7) = -k * cf * st;
  // A(5, 8) = 0: the vertical thrust component does not depend on yaw.

  // eq. 2.11: d(v')/dF = R e_z / m.
  B(3, 0) = (cf * cp * st + sf * sp) / mass_;
  B(4, 0) = (cf * sp * st - cp * sf) / mass_;
  B(5, 0) = (ct * cf) / mass_;

  // Attitude rows depend on the attitude states and torques only.
  attitude_.jacobians(x.segment<6>(6), u.segment<3>(1), A.block<6, 6>(6, 6), B.block<6, 3>(6, 1));
}

Vec FullStateModel::hover_input() const {
  Vec u = Vec::Zero(kNu);
  u(0) = mass_ * gravity_;
  return u;
}

}  // namespace epc
