#pragma once
// Translational (position-loop) model of the cascaded controller.
#include "epc/dynamics/model.hpp"
#include "epc/dynamics/vehicle.hpp"

namespace epc {

/// Outer (position) loop: x = [px py pz vx vy vz] (m, m/s; world frame, z up),
/// u = desired acceleration [ax ay az] (m/s^2, world frame) with gravity already compensated;
/// the attitude loop turns it into thrust m (a + g e_z) and an attitude. Linear double
/// integrator p' = v, v' = u (eq. 2.5 with the acceleration as input). Hover input 0.
class OuterLoopModel final : public DynamicsModel {
 public:
  static constexpr int kNx = 6;
  static constexpr int kNu = 3;

  OuterLoopModel() = default;
  /// The double integrator does not depend on the vehicle; accepted for uniform construction.
  explicit OuterLoopModel(const VehicleParams& /*params*/) {}

  int nx() const override { return kNx; }
  int nu() const override { return kNu; }
  const char* name() const override { return "outer_loop"; }
  bool is_linear() const override { return true; }
  /// x (6), u (3) -> xdot (6). Does not allocate.
  void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const override;
  /// A (6 x 6) = [[0 I];[0 0]], B (6 x 3) = [[0];[I]]. Does not allocate.
  void jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const override;
  /// Zero (3). Allocates.
  Vec hover_input() const override;
};

}  // namespace epc
