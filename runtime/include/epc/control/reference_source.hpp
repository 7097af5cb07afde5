#pragma once
// Where a controller reads its reference from (report chapter 5, fig. 5.1: the trajectory
// manager feeds the controller wrapper). Onboard it is the trajectory manager
// (epc::flight::TrajectoryManager); the compiler's simulations wrap a sampled Trajectory. The
// parameter formers and controllers only see this interface, so the same code forms the QP
// parameters in flight and in simulation.
#include "epc/control/full_state_parameters.hpp"

namespace epc {

class ReferenceSource {
 public:
  virtual ~ReferenceSource() = default;
  /// The reference at time t [s]: position, velocity and the flat output (acceleration, jerk,
  /// snap, yaw and its rate and acceleration), world frame, z up. Defined and finite for every
  /// t a controller looks ahead to (t .. t + N dt). Must not allocate or throw.
  virtual void sample(double t, StateReference& out) const = 0;
};

}  // namespace epc
