#pragma once
// Reference trajectories with the derivatives the controllers need. Position-loop
// references here; the full generator family (waypoint polynomials, CSV input,
// randomized families) builds on the same interface.
#include <memory>
#include <vector>

#include "epc/types.hpp"

namespace epc::compiler {

/// One reference sample, world frame, z up, SI units.
struct ReferenceSample {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Vec3 a = Vec3::Zero();
  Vec3 j = Vec3::Zero();  ///< jerk
  Vec3 s = Vec3::Zero();  ///< snap
};

class Trajectory {
 public:
  virtual ~Trajectory() = default;
  virtual ReferenceSample sample(double t) const = 0;
  virtual double duration() const = 0;
};

/// Circle of radius R in the plane z = height, centred at (cx, cy), speed v (> 0
/// counter-clockwise), starting at angle 0, i.e. at (cx + R, cy, height).
class CircleTrajectory final : public Trajectory {
 public:
  CircleTrajectory(double radius, double speed, double height, double duration, double cx = 0,
                   double cy = 0);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  double radius_, omega_, height_, duration_, cx_, cy_;
};

/// Rest-to-rest 7th-order polynomial s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7
/// (zero velocity, acceleration and jerk at both ends) from `start` to `start + delta`
/// in time T, then back in time T, repeated for `duration`.
class BackAndForthLine final : public Trajectory {
 public:
  BackAndForthLine(const Vec3& start, const Vec3& delta, double segment_time, double duration);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  Vec3 start_, delta_;
  double T_, duration_;
};

/// The s(tau) above and its first four derivatives with respect to tau.
void rest_to_rest_7(double tau, double out[5]);

}  // namespace epc::compiler
