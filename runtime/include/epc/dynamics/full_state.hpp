#pragma once
// Full-state 12-dimensional multirotor model for single-loop control (section 2.1.1).
#include "epc/dynamics/inner_loop.hpp"
#include "epc/dynamics/model.hpp"
#include "epc/dynamics/vehicle.hpp"

namespace epc {

/// Full state: x = [px py pz vx vy vz phi theta psi wx wy wz] (eq. 2.1; m, m/s, rad, rad/s;
/// position and velocity in the world frame, z up; body rates in the body frame),
/// u = [F tau_x tau_y tau_z] (eq. 2.2; total thrust along z_B in N, body torques in N m).
/// Dynamics eq. 2.4-2.9 (eq. 2.6 in the corrected form v_z' = (F/m) cos(theta) cos(phi) - g),
/// analytic Jacobians (eq. 2.10-2.11, corrected). Hover input [m g, 0, 0, 0].
///
/// The Euler kinematics are singular at theta = +-pi/2; f and the Jacobians are non-finite there.
class FullStateModel final : public DynamicsModel {
 public:
  static constexpr int kNx = 12;
  static constexpr int kNu = 4;

  /// `params` must pass validate(); the model does not check it. Does not allocate.
  explicit FullStateModel(const VehicleParams& params);

  int nx() const override { return kNx; }
  int nu() const override { return kNu; }
  const char* name() const override { return "full_state"; }
  bool is_linear() const override { return false; }
  /// x (12), u (4) -> xdot (12). Does not allocate.
  void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const override;
  /// A (12 x 12), B (12 x 4). Does not allocate.
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const override;
  /// [m g, 0, 0, 0] (4). Allocates.
  Vec hover_input() const override;

  double mass() const { return mass_; }
  double gravity() const { return gravity_; }

 private:
  double mass_;
  double gravity_;
  InnerLoopModel attitude_;  // rows 6..11 are exactly the attitude-loop model
};

}  // namespace epc
