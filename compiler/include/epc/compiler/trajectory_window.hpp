#pragma once
// A window of another reference, flown from its middle: the reference of a flight restarted
// at time `start` of `base`, optionally played faster or slower. A refinement flight
// (explore/refinement.hpp) uses it to fly again the stretch of a validation reference where
// a database missed, from the state the vehicle was in, so that exploration reaches the
// lag and the speeds a long flight builds up without flying the whole flight again.
#include <memory>

#include "epc/compiler/trajectory.hpp"

namespace epc::compiler {

class TrajectoryWindow final : public Trajectory {
 public:
  /// sample(t) = base.sample(start + scale t) with the derivatives of that time map (the
  /// k-th derivative times scale^k); duration() = `duration`. scale > 0 and duration > 0
  /// (std::invalid_argument otherwise). Before t = 0 and after the base's end the base's own
  /// contract holds (held or periodic).
  TrajectoryWindow(std::shared_ptr<const Trajectory> base, double start, double duration,
                   double scale = 1.0);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  std::shared_ptr<const Trajectory> base_;
  double start_, duration_, scale_;
};

}  // namespace epc::compiler
