#pragma once
// Reference trajectories with the derivatives the controllers need: position and its first
// four derivatives (the feedforward of report eq. 2.12-2.24 needs jerk and snap) and yaw with
// its first two. This header holds the interface and the analytic generators; waypoint
// polynomials are in trajectory_polynomial.hpp, recorded flights (CSV) in trajectory_csv.hpp,
// seeded families of trajectories in trajectory_family.hpp.
//
// Contract of every Trajectory: sample(t) is defined and finite for every t (an MPC looks
// ahead past the end). Generators with a natural end (polynomials, steps, CSV flights) hold
// their final position at rest after duration(); the periodic ones (circle, back-and-forth
// line, lemniscate) keep repeating their motion, so that the look-ahead sees no artificial
// stop. Before t = 0 the held generators hold their start.
#include <memory>
#include <vector>

#include "epc/types.hpp"

namespace epc::compiler {

/// One reference sample, world frame, z up, SI units. Yaw is a continuous angle (not wrapped
/// to (-pi, pi]): yaw_rate is its exact derivative everywhere.
struct ReferenceSample {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Vec3 a = Vec3::Zero();
  Vec3 j = Vec3::Zero();  ///< jerk
  Vec3 s = Vec3::Zero();  ///< snap
  double yaw = 0;         ///< [rad]
  double yaw_rate = 0;    ///< [rad/s]
  double yaw_acc = 0;     ///< [rad/s^2]
};

class Trajectory {
 public:
  virtual ~Trajectory() = default;
  /// The reference at time t [s]; defined for every t (see the contract above).
  virtual ReferenceSample sample(double t) const = 0;
  /// Length of the flight [s].
  virtual double duration() const = 0;
};

/// Bounds on a reference that keep a build finite and its numbers meaningful
/// (docs/trajectories.md, "Limits"). The defaults hold for any multirotor flight; a family's
/// `limits:` block raises (or lowers) them where a reference needs it.
struct ReferenceLimits {
  double max_duration = 3600;  ///< flight length [s]: a longer one is refused up front
  long max_samples = 1000000;  ///< CSV rows: checked while reading, before any fit
  double min_step = 1e-4;      ///< least time between CSV rows [s] (10 kHz)
  double max_step = 10;        ///< most time between CSV rows [s]
  double max_position = 1e4;   ///< |px|, |py|, |pz| [m], given in a CSV
  double max_yaw = 1e4;        ///< |yaw| [rad], given in a CSV
  /// |v| and |a| per axis [m/s, m/s^2], given in a CSV or derived from its positions by the
  /// smoothing; the higher derivatives given in a CSV are bounded by 1e9.
  double max_speed = 100, max_acceleration = 1000;
};

/// How a planar generator sets yaw.
enum class YawMode {
  kConstant,  ///< yaw = the given angle, zero rates
  kVelocity,  ///< the vehicle faces its horizontal velocity (continuous, unwrapped)
};

/// Sets r.yaw, r.yaw_rate, r.yaw_acc to face the horizontal velocity of r (from r.v, r.a,
/// r.j). r.yaw is the principal value atan2(vy, vx); a caller that needs a continuous angle
/// adds the multiple of 2 pi its geometry implies. Undefined (rates non-finite) where the
/// horizontal speed vanishes.
void face_velocity(ReferenceSample& r);

/// Circle of radius R in the plane z = height, centred at (cx, cy), speed v (> 0
/// counter-clockwise), starting at angle 0, i.e. at (cx + R, cy, height). Periodic: continues
/// past duration().
class CircleTrajectory final : public Trajectory {
 public:
  CircleTrajectory(double radius, double speed, double height, double duration, double cx = 0,
                   double cy = 0);
  /// The same circle with a yaw reference: constant `yaw`, or facing the velocity (then yaw
  /// starts at +-pi/2 and grows with the angle travelled).
  CircleTrajectory(double radius, double speed, double height, double duration, double cx,
                   double cy, YawMode yaw_mode, double yaw = 0);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  double radius_, omega_, height_, duration_, cx_, cy_;
  YawMode yaw_mode_ = YawMode::kConstant;
  double yaw_ = 0;
};

/// Rest-to-rest 7th-order polynomial s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7
/// (zero velocity, acceleration and jerk at both ends) from `start` to `start + delta`
/// in time T, then back in time T, repeated for `duration`. Periodic: continues past
/// duration(). Yaw is constant (`yaw`, default 0).
class BackAndForthLine final : public Trajectory {
 public:
  BackAndForthLine(const Vec3& start, const Vec3& delta, double segment_time, double duration,
                   double yaw = 0);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  Vec3 start_, delta_;
  double T_, duration_, yaw_;
};

/// The s(tau) above and its first four derivatives with respect to tau.
void rest_to_rest_7(double tau, double out[5]);

/// Figure eight (lemniscate of Gerono) in the plane z = height around (cx, cy):
/// x = cx + a sin(w t), y = cy + (a / 2) sin(2 w t), w = 2 pi / period. Starts at the centre
/// heading north-east. Its horizontal speed never vanishes, so kVelocity yaw is defined
/// everywhere. Periodic: continues past duration().
class LemniscateTrajectory final : public Trajectory {
 public:
  LemniscateTrajectory(double half_length, double period, double height, double duration,
                       double cx = 0, double cy = 0, YawMode yaw_mode = YawMode::kConstant,
                       double yaw = 0);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }

 private:
  double a_, omega_, height_, duration_, cx_, cy_;
  YawMode yaw_mode_;
  double yaw_;
};

/// One setpoint of a step reference: from time `t` on, hold position `p` with yaw `yaw`.
struct StepSetpoint {
  double t = 0;
  Vec3 p = Vec3::Zero();
  double yaw = 0;
};

/// Piecewise-constant position setpoints: the reference jumps at each setpoint time and every
/// derivative is zero. It is the classic step-response test of a tracking controller (the
/// report's feedback-only case, Fig. 2.4): the MPC sees a position error and no feedforward.
/// Setpoint times must increase strictly and the first must be 0 (checked:
/// std::invalid_argument). Holds the last setpoint after duration().
class StepTrajectory final : public Trajectory {
 public:
  StepTrajectory(std::vector<StepSetpoint> setpoints, double duration);
  ReferenceSample sample(double t) const override;
  double duration() const override { return duration_; }
  const std::vector<StepSetpoint>& setpoints() const { return setpoints_; }

 private:
  std::vector<StepSetpoint> setpoints_;
  double duration_;
};

}  // namespace epc::compiler
