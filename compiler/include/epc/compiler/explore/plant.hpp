#pragma once
// The vehicle as the MPC sees it, during exploration and evaluation: a state estimate each
// control tick, and a held command for one control period. For the outer (position) loop
// the state is [p; v] and the command a desired acceleration; two plants fly it, the
// translational double integrator discretized exactly at the control period (fast; the
// MPC's own model) and the nonlinear rigid body of the simulator with its attitude loop,
// mixer and actuator saturation (what a vehicle would do). For the full-state model the
// state is the 12-vector of eq. 2.1 and the command the wrench [F tau] (eq. 2.2), flown
// through the mixer and its rotor limits on the same rigid body.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// What one tick hands the plant: the MPC's whole plan U = [u_0; ...; u_{N-1}] (N nu, or just
/// u_0 when no plan is known, e.g. after a fallback), its step, and the reference at the tick
/// (yaw for the attitude loop of a cascaded plant; jerk and snap for attitude feedforward).
struct PlantCommand {
  ConstVecRef plan;
  double plan_dt = 0.0;
  const ReferenceSample* reference = nullptr;
  /// Cascaded plants: the attitude loop gets the reference's body rates and angular
  /// acceleration (from its jerk and snap, eq. 2.17-2.24) as feedforward.
  bool attitude_feedforward = false;
};

class Plant {
 public:
  virtual ~Plant() = default;
  /// Starts a flight at position p, velocity v (world frame) and yaw, level, at time 0.
  virtual void reset(const Vec3& p, const Vec3& v, double yaw) = 0;
  /// Mid-flight: moves the vehicle by dp and changes its velocity by dv, the rest of its state
  /// as it was (Simulator::kick); the next estimate sees the moved state. Does not allocate.
  virtual void kick(const Vec3& dp, const Vec3& dv) = 0;
  /// Size of the state the controller sees: 6 ([p; v]) or 12 (eq. 2.1).
  virtual int state_size() const = 0;
  /// Size of the command: 3 (acceleration) or 4 (wrench).
  virtual int input_size() const = 0;
  /// The controller's state estimate (state_size()). Does not allocate.
  virtual void estimate(VecRef x) const = 0;
  /// Standard deviations of the estimate's errors (state_size()): what the estimator reports
  /// as its (diagonal) covariance, for robust constraint tightening. Zero for a plant that
  /// draws no noise. Does not allocate.
  virtual void estimate_std(VecRef std) const { std.setZero(); }
  /// The true state (state_size()), for figures (tracking, bounds), never for control.
  virtual void truth(VecRef x) const = 0;
  /// Holds the command's first input u_0 = plan.head(input_size()) for one control period.
  /// Does not allocate.
  virtual void apply(const PlantCommand& command) = 0;
  /// Control period [s].
  virtual double period() const = 0;
  /// Physics steps so far in which an actuator saturated (0 for the double integrator).
  virtual long saturated_steps() const { return 0; }
  /// The rigid body's true 12-state (eq. 2.1) when the plant has one; false for the double
  /// integrator (x untouched).
  virtual bool vehicle_state(VecRef x12) const {
    static_cast<void>(x12);
    return false;
  }
  /// True when apply() uses the whole plan (an inner MPC builds its reference from it), so a
  /// database query should evaluate it.
  virtual bool wants_plan() const { return false; }
};

/// The 12-state (eq. 2.1) of a level vehicle at rest in attitude: position p, velocity v,
/// heading yaw, zero roll, pitch and body rates, written into x12 (12). Does not allocate.
inline void level_state(const Vec3& p, const Vec3& v, double yaw, VecRef x12) {
  x12.setZero();
  x12.head<3>() = p;
  x12.segment<3>(3) = v;
  x12(8) = yaw;
}

/// Builds fresh plants; each flight (possibly on its own thread) gets its own, seeded by
/// `stream`, a value derived from the build seed and the trajectory's index.
class PlantFactory {
 public:
  virtual ~PlantFactory() = default;
  virtual std::unique_ptr<Plant> make(std::uint64_t stream) const = 0;
  virtual double period() const = 0;
  /// The MPC model the plants are flown by: "outer_loop" or "full_state".
  virtual const char* model() const = 0;
  virtual std::string describe() const = 0;
};

/// The exact discretization of the 3-axis double integrator at `period`.
std::unique_ptr<PlantFactory> double_integrator_plants(double period);

/// Makes each plant's attitude controller (e.g. an inner-loop MPC); empty = the simulator's PD.
using AttitudeFactory = std::function<std::shared_ptr<AttitudeController>()>;

/// The simulator's nonlinear rigid body with its attitude loop and actuator limits; the
/// control period is 1 / options.outer_rate_hz. Each plant's estimate noise is seeded from
/// its stream (options.seed is replaced). With `attitude`, every plant flies its own
/// controller from it as the attitude loop, and hands it the outer plan (wants_plan()) when
/// the controller has a reference horizon. Throws std::invalid_argument for unusable options.
std::unique_ptr<PlantFactory> rigid_body_plants(const VehicleConfig& vehicle,
                                                const SimulatorOptions& options,
                                                AttitudeFactory attitude = {});

/// The same rigid body flown by the full-state MPC: the command is the wrench [F tau],
/// allocated to the rotors by the mixer (with its saturation) and held for one control period
/// (1 / options.outer_rate_hz); no attitude loop. The estimate is the true 12-state plus the
/// Gaussian noise of options.noise, drawn at each tick. Throws std::invalid_argument for
/// unusable options.
std::unique_ptr<PlantFactory> full_state_plants(const VehicleConfig& vehicle,
                                                const SimulatorOptions& options);

}  // namespace epc::compiler
