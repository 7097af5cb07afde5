#pragma once
// Rotor layout and thrust limits of a multirotor: what turns a commanded wrench
// [F tau_x tau_y tau_z] (the full-state input of eq. 2.2) into per-rotor thrusts.
#include <string>
#include <vector>

#include "epc/dynamics/vehicle.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// [F tau_x tau_y tau_z]: total thrust along z_B [N] and body torques [N m] (eq. 2.2).
using Wrench = Eigen::Matrix<double, 4, 1>;

/// One rotor. Its thrust acts along +z_B at `position` (body frame, m, from the centre of mass).
struct Rotor {
  Vec3 position = Vec3::Zero();
  double spin = 1.0;  // spin +1 counter-clockwise seen from above, -1 clockwise
};

/// Rotors and their per-rotor limits.
///
/// Rotor i with thrust f_i >= 0 contributes to the body wrench
///   F     += f_i
///   tau_x += y_i f_i                 (r_i x f_i e_z, x component)
///   tau_y += -x_i f_i                (r_i x f_i e_z, y component)
///   tau_z += -spin_i k f_i           (drag reaction: a rotor turning counter-clockwise
///                                     pushes the airframe clockwise)
/// with k = yaw_moment_coefficient [N m per N of thrust, i.e. m]. The rotor height z_i does
/// not enter: the thrust is parallel to z_B.
struct ActuatorConfig {
  std::vector<Rotor> rotors;
  double min_thrust = 0;              ///< N per rotor (idle), >= 0
  double max_thrust = 0;              ///< N per rotor, > min_thrust
  double yaw_moment_coefficient = 0;  ///< N m of yaw reaction per N of rotor thrust, > 0

  /// Empty if usable, otherwise a message naming the first problem: at least 4 rotors with
  /// finite positions and spin +-1, 0 <= min_thrust < max_thrust, a positive yaw coefficient,
  /// an allocation matrix of rank 4 (every wrench direction reachable), and a pseudo-inverse
  /// that gives every rotor a positive share of the collective thrust (the centre of mass
  /// lies inside the layout). Allocates.
  std::string validate() const;

  /// Empty if validate() passes and the hover wrench [m g 0 0 0] is allocated strictly inside
  /// [min_thrust, max_thrust] on every rotor; otherwise a message. Allocates.
  std::string validate_hover(const VehicleParams& vehicle) const;

  /// The 4 x n allocation matrix above: wrench = allocation() * thrusts. Allocates.
  Mat allocation() const;
};

/// A flat symmetric layout: `arms` rotors at distance `arm_length` [m] from the centre in
/// the x_B-y_B plane, rotor i at the angle first_arm_angle + 2 pi i / arms from x_B
/// (counter-clockwise seen from above), spins alternating and starting with `first_spin`.
/// Allocates.
std::vector<Rotor> symmetric_rotor_layout(int arms, double arm_length, double first_arm_angle,
                                          double first_spin = 1.0);

/// The report's 3.86 kg hexarotor (section 2.6) in "x" configuration (arms at +-30, +-90,
/// +-150 degrees, 0.4 m long), 0.4 N idle and 13 N maximum thrust per rotor (a 78 N total,
/// about twice the 37.9 N hover thrust), yaw coefficient 0.016 m (a 13-inch propeller's
/// torque-to-thrust ratio). For another vehicle the thrust limits scale with its weight
/// m g / (3.86 kg * 9.81 m/s^2), so that the thrust-to-weight ratio stays the same; the
/// layout does not change. This is what a vehicle config without an `actuators` block gets.
/// Allocates.
ActuatorConfig default_actuators(const VehicleParams& vehicle);

}  // namespace epc::compiler
