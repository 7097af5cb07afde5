#pragma once
// Seeded families of reference trajectories: the training and evaluation sets of a database
// build. Member i of a family is a pure function of (spec, i): its random numbers come from
// a stream derived from (seed, i) alone, so a parallel or sharded build can make member i
// without making the others, and every platform makes the same member bit for bit (the
// generator and the uniform mapping are written here, not taken from <random>, whose
// distributions are implementation-defined).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "epc/compiler/trajectory.hpp"
#include "epc/compiler/trajectory_csv.hpp"
#include "epc/compiler/trajectory_polynomial.hpp"
#include "epc/compiler/trajectory_recorded.hpp"
#include "epc/compiler/trajectory_stochastic.hpp"

namespace epc::compiler {

/// SplitMix64 (Steele, Lea, Flood 2014): 64-bit state, full period, passes BigCrush; small
/// and exactly specified, which is what reproducibility needs.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t state) : state_(state) {}
  std::uint64_t next();
  /// Uniform in [0, 1): the top 53 bits as a fraction.
  double uniform();
  /// Uniform in [lo, hi) (lo when lo == hi).
  double uniform(double lo, double hi);
  /// Uniform integer in [lo, hi].
  int uniform_int(int lo, int hi);

 private:
  std::uint64_t state_;
};

/// The SplitMix64 output function applied to x (a bijective 64-bit mix).
std::uint64_t splitmix64_mix(std::uint64_t x);
/// Stream of member i: SplitMix64(splitmix64_mix(seed ^ splitmix64_mix(i + 1))), so nearby
/// seeds and indices give unrelated streams.
SplitMix64 member_stream(std::uint64_t seed, int i);

/// A parameter drawn uniformly from [lo, hi], or fixed when lo == hi. A draw always takes
/// one number from the stream, so fixing one parameter does not change the others.
struct Range {
  double lo = 0, hi = 0;
  static Range fixed(double v) { return {v, v}; }
  double draw(SplitMix64& rng) const { return rng.uniform(lo, hi); }
};

struct IntRange {
  int lo = 0, hi = 0;
  int draw(SplitMix64& rng) const { return rng.uniform_int(lo, hi); }
};

/// An axis-aligned box [m].
struct Box {
  Range x{-1, 1}, y{-1, 1}, z{0.5, 1.5};
  Vec3 draw(SplitMix64& rng) const;
};

enum class TrajectoryKind {
  kCircle,
  kLine,
  kPolynomial,
  kRandomWaypoints,
  kStep,
  kLemniscate,
  kCsv,
  kStochastic
};
/// "circle", "line", "polynomial", "random_waypoints", "step", "lemniscate", "csv",
/// "stochastic".
const char* to_string(TrajectoryKind kind);

/// What a family draws. Each kind reads the fields listed with it; docs/trajectories.md
/// gives the YAML keys and defaults.
struct TrajectoryFamilySpec {
  TrajectoryKind kind = TrajectoryKind::kCircle;
  int count = 1;
  std::uint64_t seed = 0;
  /// Flight length [s]; for polynomial, random_waypoints and step the least length (a
  /// longer plan is kept, a shorter one holds its end). Not used by csv.
  double duration = 20;

  // circle: radius, speed, height, center_x, center_y, yaw_mode, yaw
  // lemniscate: size (half-length), period, height, center_x, center_y, yaw_mode, yaw
  // line (BackAndForthLine from (center_x, center_y, height)): length, direction (heading of
  //   the line in the xy-plane [rad]), climb (its z change), segment_time, yaw
  Range radius = Range::fixed(2), speed = Range::fixed(2), height = Range::fixed(1);
  Range center_x = Range::fixed(0), center_y = Range::fixed(0);
  Range size = Range::fixed(2), period = Range::fixed(10);
  Range length = Range::fixed(2), direction = Range::fixed(0), climb = Range::fixed(0);
  Range segment_time = Range::fixed(2);
  YawMode yaw_mode = YawMode::kConstant;
  Range yaw = Range::fixed(0);  ///< constant yaw, or per waypoint / setpoint [rad]

  // random_waypoints: waypoints (count), box, max_speed, max_acceleration, yaw
  // step: steps (count), box, hold (time per setpoint [s]), yaw
  IntRange waypoints{4, 4}, steps{3, 3};
  Box box;
  double max_speed = 2, max_acceleration = 5;
  Range hold = Range::fixed(2);

  // polynomial: fixed waypoints, segment_times (empty: fit_within_limits with max_speed and
  // max_acceleration), jitter (each member moves each waypoint by up to +-jitter per axis)
  std::vector<Waypoint> polynomial_waypoints;
  std::vector<double> segment_times;
  double jitter = 0;

  // stochastic: start (center_x, center_y, height), yaw, and the motion's statistics
  StochasticSpec stochastic;

  // every kind but csv: members as recorded logs (trajectory_recorded.hpp), when enabled
  RecordedSpec recorded;

  // csv: one member per file, in order
  std::vector<std::string> files;
  CsvOptions csv;

  /// Bounds of every member (make() refuses a longer flight); csv members use csv.limits.
  ReferenceLimits limits;
};

class TrajectoryFamily {
 public:
  /// Throws std::invalid_argument for a spec that cannot make members (count < 1, csv count
  /// not the number of files, polynomial without waypoints or with the wrong number of
  /// times, fewer than 2 random waypoints or 1 step).
  explicit TrajectoryFamily(TrajectoryFamilySpec spec);

  int count() const { return spec_.count; }
  const TrajectoryFamilySpec& spec() const { return spec_; }
  /// Member i (0 <= i < count(), else std::out_of_range): a pure function of (spec, i).
  /// csv members read their file each time (CsvError when it is bad). Throws
  /// std::invalid_argument for a member that flies longer than limits.max_duration, and for
  /// a recorded-style member whose log does not pass the CSV import's limits.
  std::unique_ptr<Trajectory> make(int i) const;
  /// One line naming member i and the parameters it drew, e.g.
  /// "circle[3] radius=1.82 speed=0.91 height=1.37 center=(0,0) yaw=constant 0".
  std::string describe(int i) const;

 private:
  std::unique_ptr<Trajectory> build(int i, std::string* description) const;
  TrajectoryFamilySpec spec_;
};

}  // namespace epc::compiler
