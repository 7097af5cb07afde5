#pragma once
// Rotational (attitude-loop) model of the cascaded controller.
#include "epc/dynamics/model.hpp"
#include "epc/dynamics/vehicle.hpp"

namespace epc {

/// Inner (attitude) loop: x = [phi theta psi wx wy wz] (ZYX Euler angles in rad, body rates in
/// rad/s), u = body torques [tau_x tau_y tau_z] (N m). Euler kinematics eq. 2.9 and Euler's
/// rigid-body equation eq. 2.8 with the inertia of VehicleParams. Hover input 0.
///
/// The kinematics are singular at theta = +-pi/2 (see euler_rates_from_body_rates); f and the
/// Jacobians are non-finite there.
class InnerLoopModel final : public DynamicsModel {
 public:
  static constexpr int kNx = 6;
  static constexpr int kNu = 3;

  /// Copies the inertia and precomputes its inverse. `params` must pass validate(); the model
  /// does not check it. Does not allocate.
  explicit InnerLoopModel(const VehicleParams& params);

  int nx() const override { return kNx; }
  int nu() const override { return kNu; }
  const char* name() const override { return "inner_loop"; }
  bool is_linear() const override { return false; }
  /// x (6), u (3) -> xdot (6). Does not allocate.
  void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const override;
  /// A (6 x 6), B (6 x 3) = [[0];[I^-1]]. Does not allocate.
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const override;
  /// Zero (3). Allocates.
  Vec hover_input() const override;

  const Mat3& inertia() const { return inertia_; }
  const Mat3& inertia_inverse() const { return inertia_inv_; }

 private:
  Mat3 inertia_;
  Mat3 inertia_inv_;
};

}  // namespace epc
