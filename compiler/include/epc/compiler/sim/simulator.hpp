#pragma once
// Closed-loop vehicle simulator: the nonlinear rigid body of eq. 2.4-2.9 under a cascaded
// controller. The outer (position) loop is the caller: once per outer period it hands in a
// desired acceleration; the simulator turns it into thrust and attitude (differential
// flatness, eq. 2.13), runs the attitude loop, the mixer with rotor saturation, and RK4.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/actuators.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/attitude_controller.hpp"
#include "epc/compiler/sim/estimate_uncertainty.hpp"
#include "epc/compiler/sim/mixer.hpp"
#include "epc/compiler/sim/noise.hpp"
#include "epc/compiler/sim/wind_field.hpp"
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
  /// Time- and space-varying factor on `noise` (robust experiments); off by default.
  EstimateUncertainty uncertainty;
  /// The row-of-fans wind field (report section 4.3) as a drag acceleration on the rigid
  /// body; off unless has_wind. Its noise has its own stream (seeded from `seed`), so that
  /// switching the wind on leaves the estimate noise unchanged.
  bool has_wind = false;
  WindConfig wind;
  std::uint64_t seed = 0;  // noise stream; same seed -> same run, bitwise

  /// Empty if usable, else a message naming the bad option: physics_rate_hz >= 1000, the
  /// physics rate an integer multiple of the inner rate and the inner rate an integer multiple
  /// of the outer rate (to 1e-9 relative: the loops stay in phase, so that one outer period
  /// is a whole number of inner periods and of physics steps), 0 < max_tilt < pi/2, positive
  /// gains, non-negative finite noise. Allocates.
  std::string validate() const;
};

/// What the outer (position) loop hands the simulator for one outer period: the command to hold
/// and, optionally, its own predicted plan and the reference's derivatives, from which the
/// simulator builds the attitude loop's reference horizon (docs/cascaded.md).
struct OuterCommand {
  /// Desired acceleration [m/s^2], world frame, gravity compensated (0 = hover), held for the
  /// outer period: it sets the thrust and the attitude reference of every inner tick.
  Vec3 acceleration = Vec3::Zero();
  double yaw = 0;       ///< heading psi at the start of the period [rad]
  double yaw_rate = 0;  ///< psi' [rad/s]; the heading is integrated within the period
  double yaw_acc = 0;   ///< psi'' [rad/s^2]; integrated too (twice) when non-zero

  /// The outer MPC's plan (optional): accelerations a_0..a_{plan_steps-1}, 3 doubles each
  /// (world frame, as `acceleration`), a_i held over [i plan_dt, (i + 1) plan_dt) from the start
  /// of this outer period (the zero-order hold of the outer model; a time within 1e-9 steps of
  /// a boundary belongs to the later step); past the end the last one is held. It shapes the
  /// attitude controller's reference horizon only: thrust and the current reference come from
  /// `acceleration` (normally a_0). Not owned; read during step_outer only. nullptr / 0 = no
  /// plan: the horizon holds `acceleration`.
  const double* plan = nullptr;
  int plan_steps = 0;
  double plan_dt = 0;  ///< s, the outer MPC's prediction step

  /// With attitude_feedforward the desired body rates and angular acceleration are those of
  /// differential flatness (flat_feedforward, eq. 2.12-2.24) for the acceleration, `jerk`,
  /// `snap` and the yaw derivatives; without it they are zero apart from the yaw rate,
  /// r = yaw_rate (z_d . z_W) (eq. 2.19 as printed), which is what step_outer(a, yaw, rate)
  /// does.
  bool attitude_feedforward = false;
  Vec3 jerk = Vec3::Zero();  ///< of the position reference [m/s^3]
  Vec3 snap = Vec3::Zero();  ///< [m/s^4]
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
/// After the period a new outer estimate [p; v] + noise is drawn. step_outer(OuterCommand) adds
/// the attitude feedforward of differential flatness and, for a predictive attitude controller,
/// the reference horizon built from the outer loop's plan (docs/cascaded.md).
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

  /// Moves the vehicle by dp and changes its velocity by dv where it is, mid-flight (a gust, a
  /// collision, an estimator's jump): attitude, rates, rotors, time and noise stream carry on;
  /// the next outer estimate is drawn anew from the moved state. Does not allocate.
  void kick(const Vec3& dp, const Vec3& dv);

  /// Holds the outer loop's command for one outer period (1/outer_rate_hz): the desired
  /// acceleration a_cmd (world frame, gravity compensated: a_cmd = 0 means hover) and a yaw
  /// reference become thrust and a desired attitude (differential-flatness style: thrust axis
  /// along a_cmd + g e_z, tilt limited to max_tilt); the attitude controller runs at
  /// inner_rate_hz, the mixer saturates, RK4 integrates eq. 2.4-2.9 at physics_rate_hz.
  /// Throws std::invalid_argument for non-finite inputs. Does not allocate (the default
  /// controller does not either).
  void step_outer(const Vec3& a_cmd, double yaw_ref, double yaw_rate_ref = 0.0);

  /// The same outer period under a richer command (OuterCommand). step_outer(a, yaw, rate) is
  /// this with only acceleration, yaw and yaw_rate set, bit for bit. Per inner tick at time
  /// tau (s = tau - t_outer into the period):
  ///   - thrust and desired attitude from `acceleration` as above (tilt limited to max_tilt,
  ///     heading yaw + yaw_rate s + yaw_acc s^2 / 2);
  ///   - desired body rates and angular acceleration: with attitude_feedforward, those of
  ///     flat_feedforward for (acceleration, jerk, snap, heading and its rates) expressed in
  ///     the desired frame, unless the tilt limit cut the thrust axis or the reference is
  ///     singular (the flatness rates then belong to another attitude; the yaw-rate-only
  ///     rates are used); else r = yaw_rate (z_d . z_W) and zero angular acceleration;
  ///     the feedforward torque by Euler's equation;
  ///   - when the controller asks for a horizon (AttitudeController::reference_horizon() = N
  ///     > 0, step dt_in = reference_step()): targets j = 0..N at tau + j dt_in, each built as
  ///     above from the plan's acceleration at s + j dt_in (`acceleration` without a plan), the
  ///     heading and the yaw rate extrapolated to that time, jerk and snap held. horizon[0] is
  ///     the tick's own reference. This is where the 100 Hz / 200 Hz rate mismatch is
  ///     resolved: the plan is sampled in time, not by index (docs/cascaded.md).
  /// Throws std::invalid_argument for a non-finite command, a plan with plan_steps < 0, a
  /// null plan with plan_steps > 0, a non-positive plan_dt or a non-finite plan entry. Does
  /// not allocate (nor does the default controller).
  void step_outer(const OuterCommand& command);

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
  /// Standard deviations of the errors of the current outer estimate (6: position, velocity)
  /// and of the last inner estimate (12): EstimateNoise scaled by the EstimateUncertainty at
  /// the time and true position they were drawn. Their squares are the diagonal covariance
  /// the estimator reports (a robust controller tightens its bounds with it).
  const Vec& outer_estimate_std() const { return outer_std_; }
  const Vec& inner_estimate_std() const { return inner_std_; }

  double time() const { return time_; }
  double outer_period() const { return 1.0 / options_.outer_rate_hz; }
  double inner_period() const { return 1.0 / options_.inner_rate_hz; }
  double physics_period() const { return 1.0 / options_.physics_rate_hz; }
  /// The wind velocity held now (zero without wind) [m/s]: drawn at reset() and at every
  /// inner tick from the field at the true position (eq. 4.11), held until the next draw
  /// (step_physics does not redraw it).
  const Vec3& wind_velocity() const { return body_.wind; }
  /// Physics steps since reset in which the mixer clipped at least one rotor.
  long saturated_physics_steps() const { return saturated_steps_; }

  /// The last inner tick's reference, rotor thrusts (n) and realised wrench.
  const AttitudeReference& attitude_reference() const { return store_.reference; }
  const Vec& rotor_thrusts() const { return thrusts_; }
  const Wrench& applied_wrench() const { return applied_; }

  const Mixer& mixer() const { return mixer_; }
  const VehicleConfig& vehicle() const { return vehicle_; }
  const SimulatorOptions& options() const { return options_; }

  /// Replaces the attitude loop (kept until replaced again); nullptr restores the PD of the
  /// options' gains. The controller is reset with the inner period. Throws
  /// std::invalid_argument when the controller asks for a reference horizon longer than
  /// kMaxReferenceHorizon steps or with a step that is not positive and finite (the horizon's
  /// storage is fixed at construction). Allocates.
  void set_attitude_controller(std::shared_ptr<AttitudeController> controller);

  /// Longest reference horizon (prediction steps) an attitude controller may ask for.
  static constexpr int kMaxReferenceHorizon = 64;

 private:
  void draw_outer_estimate();
  void draw_inner_estimate();
  // Desired thrust axis (unit) for f_des, tilt limited.
  Vec3 thrust_axis(const Vec3& f_des) const;
  // True when f_des lies inside the tilt cone (thrust_axis returns its direction).
  bool inside_tilt_cone(const Vec3& f_des) const;
  // The target at s [s] into the outer period for acceleration a (f_des = m (a + g e_z), z_d
  // its thrust axis): attitude, body rates, torque and the angular acceleration.
  void desired_target(const OuterCommand& command, const Vec3& a, const Vec3& f_des,
                      const Vec3& z_d, double s, AttitudeTarget& target,
                      Vec3& angular_acceleration) const;
  // The plan's acceleration at s [s] into the outer period (command.acceleration without one).
  Vec3 plan_acceleration(const OuterCommand& command, double s) const;
  static void check_controller(const AttitudeController& controller);

  VehicleConfig vehicle_;
  SimulatorOptions options_;
  // The rigid body of eq. 2.4-2.9 plus the drag of the wind velocity held over an inner
  // tick (eq. 4.12). Held by value so that a copied Simulator integrates its own.
  class DisturbedBody final : public DynamicsModel {
   public:
    DisturbedBody(const VehicleParams& params, const SimulatorOptions& options);
    int nx() const override { return FullStateModel::kNx; }
    int nu() const override { return FullStateModel::kNu; }
    const char* name() const override { return "full_state"; }
    bool is_linear() const override { return false; }
    void f(ConstVecRef x, ConstVecRef u, VecRef xdot) const override;
    void jacobians(ConstVecRef x, ConstVecRef u, MatRef A, MatRef B) const override {
      body.jacobians(x, u, A, B);  // without the drag: the models the MPCs use
    }
    Vec hover_input() const override { return body.hover_input(); }

    FullStateModel body;
    bool windy;  // fixed by the options
    Vec3 drag;
    Vec3 wind = Vec3::Zero();  // held over an inner tick
  };
  void draw_wind();

  DisturbedBody body_;
  WindField wind_field_;
  GaussianNoise wind_noise_;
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
  Vec outer_std_;
  Vec inner_std_;
  Vec thrusts_;
  Wrench applied_ = Wrench::Zero();
  // The last tick's reference and the storage (kMaxReferenceHorizon + 1 targets) its horizon
  // view points into. A copy points its view at its own storage, so that a copied Simulator
  // never reads another's.
  struct ReferenceStore {
    ReferenceStore();
    ReferenceStore(const ReferenceStore& other);
    ReferenceStore& operator=(const ReferenceStore& other);
    AttitudeReference reference;
    std::vector<AttitudeTarget> horizon;
  };
  ReferenceStore store_;
  double time_ = 0.0;
  long saturated_steps_ = 0;
};

}  // namespace epc::compiler
