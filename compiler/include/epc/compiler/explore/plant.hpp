#pragma once
// The vehicle as the outer (position) loop sees it, during exploration and evaluation:
// a state estimate [p; v] each control tick, and a held command for one control period.
// Two plants: the translational double integrator discretized exactly at the control
// period (fast; the MPC's own model), and the nonlinear rigid body of the simulator with
// its attitude loop, mixer and actuator saturation (what a vehicle would do).
#include <cstdint>
#include <memory>
#include <string>

#include "epc/compiler/config.hpp"
#include "epc/compiler/sim/simulator.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

class OuterPlant {
 public:
  virtual ~OuterPlant() = default;
  /// Starts a flight at position p, velocity v (world frame) and yaw, level, at time 0.
  virtual void reset(const Vec3& p, const Vec3& v, double yaw) = 0;
  /// The outer loop's state estimate [p; v] (6). Does not allocate.
  virtual void estimate(VecRef x) const = 0;
  /// The true [p; v] (6), for figures (tracking, velocity bounds), never for control.
  virtual void truth(VecRef x) const = 0;
  /// Holds the commanded acceleration (world frame, gravity compensated) and yaw reference
  /// for one control period. Does not allocate.
  virtual void apply(const Vec3& a_cmd, double yaw, double yaw_rate) = 0;
  /// Control period [s].
  virtual double period() const = 0;
  /// Physics steps so far in which an actuator saturated (0 for the double integrator).
  virtual long saturated_steps() const { return 0; }
};

/// Builds fresh plants; each flight (possibly on its own thread) gets its own, seeded by
/// `stream`, a value derived from the build seed and the trajectory's index.
class PlantFactory {
 public:
  virtual ~PlantFactory() = default;
  virtual std::unique_ptr<OuterPlant> make(std::uint64_t stream) const = 0;
  virtual double period() const = 0;
  virtual std::string describe() const = 0;
};

/// The exact discretization of the 3-axis double integrator at `period`.
std::unique_ptr<PlantFactory> double_integrator_plants(double period);

/// The simulator's nonlinear rigid body with its attitude loop and actuator limits; the
/// control period is 1 / options.outer_rate_hz. Each plant's estimate noise is seeded from
/// its stream (options.seed is replaced). Throws std::invalid_argument for unusable options.
std::unique_ptr<PlantFactory> rigid_body_plants(const VehicleConfig& vehicle,
                                                const SimulatorOptions& options);

}  // namespace epc::compiler
