#pragma once
// Piecewise 7th-order polynomials through waypoints (minimum snap), and the time allocation
// that keeps them inside speed and acceleration bounds.
//
// Per axis (x, y, z and yaw separately) the trajectory minimizes the integral of the squared
// snap subject to: passing the waypoints at the segment times, rest (zero velocity,
// acceleration and jerk) at both ends. The Euler-Lagrange condition of that problem makes
// each segment a polynomial of degree 7 with C6 continuity at the interior waypoints, and the
// conditions then count exactly 8 per segment: the minimizer is the unique solution of one
// square linear system (assembled and solved by PolynomialTrajectory, dense LU; the system
// has 8 * segments unknowns). One segment gives the report's rest-to-rest polynomial
// 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7.
//
// Snap is continuous inside the flight but not at its ends: the rest conditions fix v, a, j,
// and the snap of the first and last segment is whatever minimizes the cost; after the end
// the trajectory holds the last waypoint, so snap steps to zero there (as it does for the
// report's polynomial).
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "epc/compiler/trajectory.hpp"

namespace epc::compiler {

/// A position to pass, with an optional yaw [rad]. A waypoint without yaw keeps the yaw of
/// the one before it (the first defaults to 0). Yaw is unwrapped along the waypoints: each
/// change is taken the short way round (|change| <= pi).
struct Waypoint {
  Vec3 p = Vec3::Zero();
  std::optional<double> yaw;
};

/// Peak speed and acceleration (Euclidean norms of v and a) found by sampling.
struct PeakRates {
  double speed = 0;
  double acceleration = 0;
};

class PolynomialTrajectory final : public Trajectory {
 public:
  /// At least 2 waypoints, one positive time [s] per segment (waypoints.size() - 1 of them).
  /// The flight lasts the sum of the segment times, or `min_duration` when that is longer
  /// (holding the last waypoint at rest meanwhile). Throws std::invalid_argument on bad
  /// sizes or times. Allocates (8 * segments)^2 doubles while solving.
  PolynomialTrajectory(const std::vector<Waypoint>& waypoints,
                       const std::vector<double>& segment_times, double min_duration = 0);

  /// One segment from `from` to `to` in time T, at rest at both ends (report section 2.6).
  static PolynomialTrajectory rest_to_rest(const Vec3& from, const Vec3& to, double T,
                                           double yaw_from = 0, double yaw_to = 0);

  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

  int segments() const { return static_cast<int>(times_.size()); }
  const std::vector<double>& segment_times() const { return times_; }
  /// Start time of each segment and the end of the last (segments() + 1 values).
  const std::vector<double>& knots() const { return knots_; }
  /// The waypoints' yaw after unwrapping (segments() + 1 values).
  const std::vector<double>& waypoint_yaw() const { return yaw_; }

  /// Derivative `order` (0..7) with respect to time of channel `axis` (0..2 position x, y,
  /// z; 3 yaw) of segment `segment`'s polynomial at time t, evaluated even outside that
  /// segment's interval: continuity at a join is checked by evaluating both neighbours there.
  double segment_derivative(int segment, int axis, int order, double t) const;

  /// Peak speed and acceleration over the polynomial part, sampled `per_segment` times per
  /// segment (plus the ends).
  PeakRates peaks(int per_segment = 200) const;

 private:
  using Coefficients = Eigen::Matrix<double, 8, 4>;  ///< tau^k (rows) per channel (cols)

  std::vector<double> times_, knots_, yaw_;
  std::vector<Coefficients> coefficients_;  ///< in the segment's own tau = (t - t_i) / T_i
  double duration_ = 0;
};

/// The report's rest-to-rest examples (section 2.6.2): 4 m in 1.5 s (simulation) and 2.5 m
/// in 1.3 s (hexarotor flight), here along +y from (0, 0, 1) with yaw 0.
enum class ReportExample { kFourMetersIn1_5s, kTwoAndAHalfMetersIn1_3s };
PolynomialTrajectory report_rest_to_rest(ReportExample example);

/// Minimum-snap polynomial through `waypoints` whose peak speed and acceleration stay within
/// the bounds (norms, > 0). Segment times start proportional to what each segment needs at
/// the bounds (distance / max_speed, sqrt(distance / max_acceleration), yaw change at
/// 1 rad/s), then all are scaled by one factor k: that scales speed by 1/k and acceleration
/// by 1/k^2 exactly, so k = max(speed / max_speed, sqrt(acceleration / max_acceleration))
/// from sampled peaks, and the result is checked again on a four times finer grid (scaled
/// once more if sampling had missed the peak; a 1e-4 margin keeps the bounds strict between
/// grid points). The flight lasts at least `min_duration`.
/// Throws std::invalid_argument for non-positive bounds or fewer than 2 waypoints.
PolynomialTrajectory fit_within_limits(const std::vector<Waypoint>& waypoints, double max_speed,
                                       double max_acceleration, double min_duration = 0);

}  // namespace epc::compiler
