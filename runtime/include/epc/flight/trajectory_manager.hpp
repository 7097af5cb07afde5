#pragma once
// Onboard reference handling (report chapter 5, the trajectory manager of fig. 5.1): a queue
// of reference segments evaluated every tick to position, velocity, acceleration, jerk, snap
// and yaw with its rate and acceleration, for the parameter formers (the outer loop reads p, v,
// a; the full-state loop the whole flat output).
//
// Every segment is a polynomial of degree <= 7 in its local time, per axis and for yaw, so one
// evaluation serves all kinds:
//   - hold: a point held (degree 0), for a duration or open-ended (until the next segment);
//   - polynomial: a piece given by the caller (planned offline or by a planner in flight);
//   - connector: a quintic from the end state of the queue (position, velocity, acceleration
//     and yaw, its rate and acceleration) to the start state of the next segment. A new
//     reference never jumps: the connector joins it with continuous position, velocity and
//     acceleration, and takes the shortest duration (from min_duration, growing by 5 %) whose
//     speed, acceleration and yaw rate stay within ConnectorLimits on every axis over the
//     whole connector (checked at the polynomial's exact extrema, not on samples), or within
//     the boundary states' own values where those already exceed the limits;
//   - step: a hold that starts without a connector, the deliberate jump of a step response.
//
// The queue has a fixed capacity (segments, chosen at construction); push_* either queue all
// the segments they need or none (kFull). sample() evaluates any time at or after the oldest
// live segment; advance(now) retires the segments that ended before `now`. After the last
// segment the reference holds its end position at rest (queue a hold or waypoint to stop
// smoothly). Nothing allocates or throws after construction; a push with non-finite input is
// refused (kInvalid) and changes nothing.
#include <cstdint>
#include <vector>

#include "epc/control/full_state_parameters.hpp"
#include "epc/control/reference_source.hpp"
#include "epc/types.hpp"

namespace epc::flight {

struct ConnectorLimits {
  double max_speed = 2.0;         ///< m/s, per axis
  double max_acceleration = 4.0;  ///< m/s^2, per axis
  double max_yaw_rate = 1.0;      ///< rad/s
  double min_duration = 0.2;      ///< s, the shortest connector
  double max_duration = 120.0;    ///< s: a connector that needs longer is refused
};

enum class SegmentKind : std::uint8_t { kHold, kPolynomial, kConnector, kStep };

enum class QueueStatus : std::uint8_t {
  kAccepted,
  kFull,         ///< not enough free segments; nothing queued
  kInvalid,      ///< a non-finite value, a negative duration or limits that are not positive
  kUnreachable,  ///< no connector within max_duration meets the limits
};
const char* to_string(QueueStatus s);

/// A point to fly to, its yaw and how long to stay there.
struct Waypoint {
  Vec3 p = Vec3::Zero();
  double yaw = 0.0;
  double dwell = 0.0;  ///< [s]
};

/// A caller's piece: channel i (px, py, pz, yaw) = sum_k coefficients[i][k] tau^k, tau in
/// [0, duration] seconds.
struct PolynomialPiece {
  double coefficients[4][8] = {};
  double duration = 0.0;
};

class TrajectoryManager final : public ReferenceSource {
 public:
  static constexpr int kDegree = 7;

  /// Allocates the ring of `capacity` (>= 2) segments. Starts as an open hold at the origin,
  /// yaw 0, at time 0 (reset() places it).
  TrajectoryManager(int capacity, const ConnectorLimits& limits);

  /// Drops everything and holds `p`, `yaw` from time t, open-ended.
  void reset(double t, const Vec3& p, double yaw);

  /// Appends after the queue's last segment; an open hold at the end is closed at
  /// max(now, its start). A connector from the queue's end state comes first.
  QueueStatus push_hold(double now, const Vec3& p, double yaw, double duration);
  QueueStatus push_polynomial(double now, const PolynomialPiece& piece);
  /// A list of waypoints, each reached by a connector and held for its dwell (0: passed
  /// through at rest, the next connector starting at once). All of them are queued or none
  /// (the status of the first that does not fit or cannot be reached).
  QueueStatus push_waypoints(double now, const Waypoint* points, int count);
  /// A hold at p that starts without a connector (a step input).
  QueueStatus push_step(double now, const Vec3& p, double yaw, double duration);

  /// Cuts the queue at `now`: the segment live at `now` ends there and the later ones are
  /// dropped, so that the next push joins the reference where it is at `now` (position,
  /// velocity, acceleration) instead of after the queued segments: how a new mode interrupts
  /// the reference it flies without a jump.
  void truncate(double now);
  /// Retires segments that ended before `now` (keeps at least one).
  void advance(double now);
  /// The reference at t (clamped to the oldest live segment's start).
  void sample(double t, StateReference& out) const override;

  int size() const { return count_; }
  int capacity() const { return static_cast<int>(ring_.size()); }
  /// Kind, start and end of the i-th live segment (0 = oldest).
  SegmentKind kind(int i) const { return at(i).kind; }
  double start(int i) const { return at(i).t0; }
  double end(int i) const { return at(i).t0 + at(i).duration; }
  /// End of the queue: +inf when the last segment is an open hold.
  double end_time() const { return end(count_ - 1); }

 private:
  struct Segment {
    SegmentKind kind = SegmentKind::kHold;
    double t0 = 0.0, duration = 0.0;  ///< duration +inf: an open hold
    double c[4][kDegree + 1] = {};
  };
  const Segment& at(int i) const {
    return ring_[static_cast<std::size_t>((head_ + i) % static_cast<int>(ring_.size()))];
  }
  Segment& back() {
    return ring_[static_cast<std::size_t>((head_ + count_ - 1) % static_cast<int>(ring_.size()))];
  }
  void append(const Segment& s);
  /// Closes an open final hold at max(now, its start); returns the time the next segment
  /// starts at.
  double close_end(double now);
  /// Derivatives 0..2 of each channel at the end of the last segment.
  void end_state(double out[4][3]) const;
  /// The connector from `from` (derivatives 0..2 per channel) to `to`, starting at t0; false
  /// when no duration within the limits meets them.
  bool connector(const double from[4][3], const double to[4][3], double t0, Segment& out) const;

  std::vector<Segment> ring_;
  int head_ = 0, count_ = 0;
  ConnectorLimits limits_;
};

}  // namespace epc::flight
