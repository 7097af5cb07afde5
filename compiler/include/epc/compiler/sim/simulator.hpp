#pragma once
// Closed-loop vehicle simulator: the nonlinear rigid body of eq. 2.4-2.9 under a cascaded
// controller. The outer (position) loop is the caller: once per outer period it hands in a
// desired acceleration; the simulator turns it into thrust and attitude (differential
// flatness, eq. 2.13), runs the attitude loop, the mixer with rotor saturation, and RK4.
#include <cstdint>
#include <memory>
#include <string>

#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/actuators.hpp"
#include "epc/compiler/sim/attitude_controller.hpp"
#include "epc/compiler/sim/mixer.hpp"
#include "epc/compiler/sim/noise.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/dynamics/integrate.hpp"

namespace epc::compiler {

/// Standard deviations of the zero-mean Gaussian errors of the state estimates.
struct EstimateNoise {
  double position_std = 0;  ///< m, per axis
  double velocity_std = 0;  ///< m/s, per axis
  double attitude_std = 0;  ///< rad, per Euler angle
  double rate_std = 0;      ///< rad/s, per body rate
};

struct SimulatorOptions {
  double physics_rate_hz = 1000;  // RK4 step of the nonlinear rigid body (>= 1 kHz)
  double outer_rate_hz = 100;     // outer (position) loop
  double inner_rate_hz = 200;     // attitude loop
  double max_tilt = 0.6;          // rad, limit on the attitude the outer command may ask for
  AttitudeGains gains;
  EstimateNoise noise;
  std::uint64_t seed = 0;  // noise stream; same seed -> same run, bitwise

  /// Empty if usable, else a message naming the bad option: physics_rate_hz >= 1000, the
  /// physics rate an integer multiple of the inner rate and the inner rate an integer multiple
  /// of the outer rate (to 1e-9 relative: the loops stay in phase, so that one outer period
  /// is a whole number of inner periods and of physics steps), 0 < max_tilt < pi/2, positive
  /// gains, non-negative finite noise. Allocates.
  std::string validate() const;
};

/// One simulated vehicle (state, noise stream, controller). Not thread-safe; use one per
/// thread.
///
/// Per outer period (step_outer), for each of its inner periods:
///   - estimate: the true state plus fresh noise (EstimateNoise) on all 12 entries;
///   - thrust F = max(0, f_des . z_B(estimate)), f_des = m (a_cmd + g e_z) (eq. 2.13),
///     projected on the body's current thrust axis so that the vertical force stays near
///     m g while the tilt lags its reference;
///   - desired attitude: thrust axis along f_des, tilted at most max_tilt from vertical, and
///     heading yaw_ref + yaw_rate_ref (t - t_outer); desired body rate eq. 2.19,
///     r = yaw_rate_ref (z_B . z_W); zero feedforward angular acceleration (the command is
///     constant over the period, so the jerk and snap of eq. 2.17-2.24 are zero);
///   - torques from the attitude controller; the mixer allocates [F tau] to the rotors and
///     saturates (Mixer); the realised wrench is held for the inner period's physics steps,
///     each one RK4 step of FullStateModel (eq. 2.4-2.9).
/// After the period a new outer estimate [p; v] + noise is drawn.
class Simulator {
 public:
  /// Throws std::invalid_argument when the vehicle (VehicleParams::validate,
  /// ActuatorConfig::validate_hover) or the options (SimulatorOptions::validate) are not
  /// usable. Starts at rest at the origin (reset(0)). Allocates.
  Simulator(const VehicleConfig& vehicle, const SimulatorOptions& options);

  /// Full state x12 (eq. 2.1 ordering), time 0, saturation count 0, noise stream restarted
  /// from the seed, controller reset. Throws std::invalid_argument for a wrong size or a
  /// non-finite entry. Does not allocate.
  void reset(const Vec& x12);

  /// Holds the outer loop's command for one outer period (1/outer_rate_hz): the desired
  /// acceleration a_cmd (world frame, gravity compensated: a_cmd = 0 means hover) and a yaw
  /// reference become thrust and a desired attitude (differential-flatness style: thrust axis
  /// along a_cmd + g e_z, tilt limited to max_tilt); the attitude controller runs at
  /// inner_rate_hz, the mixer saturates, RK4 integrates eq. 2.4-2.9 at physics_rate_hz.
  /// Throws std::invalid_argument for non-finite inputs. Does not allocate (the default
  /// controller does not either).
  void step_outer(const Vec3& a_cmd, double yaw_ref, double yaw_rate_ref = 0.0);

  /// One RK4 step of length dt [s] of the bare rigid body under `wrench` [F tau] (eq. 2.2),
  /// bypassing controller, mixer and rotor limits (any wrench, zero thrust included).
  /// Advances time; draws no noise. Does not allocate.
  void step_physics(const Wrench& wrench, double dt);

  /// True 12-state (eq. 2.1 ordering).
  const Vec& state() const { return x_; }
  /// Outer-loop estimate [p; v] (6): the true state at the end of the last outer period (or
  /// at reset) plus the configured Gaussian noise, deterministic from the seed. The same value
  /// until the next step_outer or reset. Allocates; the VecRef form does not.
  Vec outer_estimate() const { return outer_estimate_; }
  void outer_estimate(VecRef out) const { out = outer_estimate_; }
  /// The 12-state estimate the attitude controller saw at the last inner tick.
  const Vec& inner_estimate() const { return inner_estimate_; }

  double time() const { return time_; }
  double outer_period() const { return 1.0 / options_.outer_rate_hz; }
  double inner_period() const { return 1.0 / options_.inner_rate_hz; }
  double physics_period() const { return 1.0 / options_.physics_rate_hz; }
  /// Physics steps since reset in which the mixer clipped at least one rotor.
  long saturated_physics_steps() const { return saturated_steps_; }

  /// The last inner tick's reference, rotor thrusts (n) and realised wrench.
  const AttitudeReference& attitude_reference() const { return reference_; }
  const Vec& rotor_thrusts() const { return thrusts_; }
  const Wrench& applied_wrench() const { return applied_; }

  const Mixer& mixer() const { return mixer_; }
  const VehicleConfig& vehicle() const { return vehicle_; }
  const SimulatorOptions& options() const { return options_; }

  /// Replaces the attitude loop (kept until replaced again); nullptr restores the PD of the
  /// options' gains. The controller is reset with the inner period. Allocates.
  void set_attitude_controller(std::shared_ptr<AttitudeController> controller);

 private:
  void draw_outer_estimate();
  void draw_inner_estimate();
  // Desired thrust axis (unit) for f_des, tilt limited.
  Vec3 thrust_axis(const Vec3& f_des) const;

  VehicleConfig vehicle_;
  SimulatorOptions options_;
  FullStateModel model_;
  Mixer mixer_;
  std::shared_ptr<AttitudeController> controller_;
  int physics_per_inner_ = 1;
  int inner_per_outer_ = 1;

  GaussianNoise noise_;
  RungeKuttaWorkspace rk4_;
  Vec x_;
  Vec u_;  // wrench as a dynamic vector for the model interface (4)
  Vec outer_estimate_;
  Vec inner_estimate_;
  Vec thrusts_;
  Wrench applied_ = Wrench::Zero();
  AttitudeReference reference_;
  double time_ = 0.0;
  long saturated_steps_ = 0;
};

}  // namespace epc::compiler
