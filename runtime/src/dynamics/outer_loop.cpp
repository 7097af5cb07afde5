#include "epc/dynamics/outer_loop.hpp"

namespace epc {

void OuterLoopModel::f(ConstVecRef x, ConstVecRef u, VecRef xdot) const {
  xdot.head<3>() = x.segment<3>(3);  // p' = v
  xdot.tail<3>() = u.head<3>();      // v' = a (gravity already compensated)
}

void OuterLoopModel::jacobians(ConstVecRef /*x*/, ConstVecRef /*u*/, MatRef A, MatRef B) const {
  A.setZero();
  B.setZero();
  A.block<3, 3>(0, 3).setIdentity();
  B.block<3, 3>(3, 0).setIdentity();
}

Vec OuterLoopModel::hover_input() const {
  return Vec::Zero(kNu);
}

}  // namespace epc
