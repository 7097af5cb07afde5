#pragma once
// Physical parameters of the multirotor shared by every dynamics model.
#include <string>

#include "epc/types.hpp"

namespace epc {

/// Rigid-body parameters of the vehicle, SI units.
///
/// The defaults describe the report's 3.86 kg hexarotor. The report gives only the mass; the
/// inertia is an estimate for that airframe (six motor/propeller groups of ~0.15 kg on 0.4 m
/// arms plus a compact central body): Ixx = Iyy = 0.082 kg m^2, Izz = 0.149 kg m^2, principal axes
/// aligned with the body axes (x forward, y left, z up along the thrust).
struct VehicleParams {
  double mass = 3.86;  ///< kg
  /// kg m^2, body frame, about the centre of mass (3 x 3, symmetric positive definite).
  Mat3 inertia = (Mat3() << 0.082, 0.0, 0.0, 0.0, 0.082, 0.0, 0.0, 0.0, 0.149).finished();
  double gravity = 9.81;  ///< m/s^2, acts along -z of the world frame

  /// Thrust that balances gravity, m g [N]. Does not allocate.
  double hover_thrust() const { return mass * gravity; }

  /// Empty string if mass > 0, gravity > 0, and the inertia is finite, symmetric (to 1e-12
  /// relative) and positive definite; otherwise a message naming the first bad field and the
  /// expected form. Allocates the returned string.
  std::string validate() const;
};

}  // namespace epc
