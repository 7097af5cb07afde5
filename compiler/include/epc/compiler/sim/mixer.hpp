#pragma once
// Control allocation: commanded wrench -> per-rotor thrusts within their limits -> realised
// wrench.
#include "epc/compiler/actuators.hpp"

namespace epc::compiler {

/// Allocates a wrench [F tau_x tau_y tau_z] to the rotors of an ActuatorConfig with the
/// Moore-Penrose pseudo-inverse P = A' (A A')^-1 of the allocation matrix A (4 x n), so
/// thrusts = P wrench (minimum-norm, exact: A P = I).
///
/// When P wrench leaves [min_thrust, max_thrust] on some rotor, the command is reduced in
/// this order of priority:
///   1. roll/pitch torque: kept whole if any collective thrust allows it, otherwise scaled
///      down (same direction) to the largest fraction that fits. A roll/pitch error tilts
///      the thrust and grows; a thrust error only moves the vehicle along z_B for a while.
///   2. collective thrust: the feasible value closest to the command, given 1.
///   3. yaw torque: scaled down (same sign) to the largest fraction that fits, given 1 and 2.
/// Each step is an exact one-dimensional search over the rotors, so the result is the best
/// thrust set in that lexicographic order along the pseudo-inverse directions.
///
/// Immutable after construction; every method is const and allocation-free, so one mixer may
/// serve several threads.
class Mixer {
 public:
  /// Throws std::invalid_argument with validate()'s message when `config` is not usable.
  /// Allocates.
  explicit Mixer(const ActuatorConfig& config);

  int rotor_count() const { return static_cast<int>(allocation_.cols()); }
  const ActuatorConfig& config() const { return config_; }
  /// A (4 x n): wrench = A thrusts.
  const Mat& allocation() const { return allocation_; }
  /// P (n x 4), the pseudo-inverse of A.
  const Mat& pseudo_inverse() const { return pseudo_inverse_; }

  /// thrusts (n) = P wrench, no limits. Does not allocate.
  void allocate(const Wrench& wrench, VecRef thrusts) const;

  /// Saturating allocation (priorities above): writes thrusts (n) inside
  /// [min_thrust, max_thrust] and returns true when the unconstrained allocation had to be
  /// changed (some rotor would have been outside its limits by more than 1e-9 max_thrust).
  /// Does not allocate.
  bool mix(const Wrench& wrench, VecRef thrusts) const;

  /// The wrench that `thrusts` (n) produce, A thrusts. Does not allocate.
  Wrench wrench(ConstVecRef thrusts) const;

 private:
  ActuatorConfig config_;
  Mat allocation_;
  Mat pseudo_inverse_;
};

}  // namespace epc::compiler
