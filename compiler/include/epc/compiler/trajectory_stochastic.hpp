#pragma once
// Stochastic references: band-limited random motion instead of a named shape, so that an
// exploration meets the broad statistics of flown references (speeds from hovering to well
// past a velocity bound, accelerations up to the vehicle's limit, long stretches where the
// vehicle lags). Each axis is a random-phase multisine, a sum of sinusoids whose
// frequencies are drawn in a band: a Gaussian-like band-limited process whose position and
// every derivative (jerk and snap included) are exact and smooth. A smooth ramp starts it
// from rest at its first point.
#include <array>
#include <vector>

#include "epc/compiler/trajectory.hpp"

namespace epc::compiler {

class SplitMix64;

/// What a stochastic member draws (docs/trajectories.md, family `stochastic`).
struct StochasticSpec {
  double speed_lo = 0.5, speed_hi = 8;        ///< rms horizontal speed per member [m/s]
  double vertical_lo = 0.1, vertical_hi = 1;  ///< rms vertical speed per member [m/s]
  double band_lo = 0.02, band_hi = 0.5;       ///< frequencies of the sinusoids [Hz], log-uniform
  int components_lo = 4, components_hi = 8;   ///< sinusoids per axis
  double max_acceleration = 12;  ///< bound on |a| per axis [m/s^2] (scales the member down)
  double ramp = 3;               ///< seconds from rest to the full motion
};

class StochasticTrajectory final : public Trajectory {
 public:
  struct Component {
    double amplitude = 0, omega = 0, phase = 0;  ///< [m], [rad/s], [rad]
  };
  /// p(t) = start + e(t) (q(t) - q(0)) with q the sum of `axes[k]` on axis k and e a
  /// septic smoothstep from 0 at t = 0 to 1 at t = ramp (all its derivatives to the fourth
  /// vanish at both ends, so the start is at rest and the motion smooth). Yaw constant (the
  /// position loop does not depend on it).
  StochasticTrajectory(const Vec3& start, std::array<std::vector<Component>, 3> axes, double ramp,
                       double duration, double yaw);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

  /// Member of `spec` drawn from `rng` (the family's member stream), starting at `start`,
  /// flying `duration` s: rms speeds drawn from the spec's ranges, then the whole motion
  /// scaled down where |a| on any axis would pass spec.max_acceleration (checked on a
  /// 20 Hz grid over the flight). `drawn_speed` receives the rms horizontal speed drawn,
  /// `scale` the factor (<= 1) the acceleration bound applied to it.
  static StochasticTrajectory draw(const StochasticSpec& spec, SplitMix64& rng, const Vec3& start,
                                   double duration, double yaw, double* drawn_speed = nullptr,
                                   double* scale = nullptr);

 private:
  // Derivatives 0..4 of the motion about `start` (no yaw).
  void motion(double t, std::array<Vec3, 5>& d) const;
  Vec3 start_;
  std::array<std::vector<Component>, 3> axes_;
  double ramp_, duration_, yaw_;
};

}  // namespace epc::compiler
