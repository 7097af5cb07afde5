#include "epc/compiler/trajectory_family.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace epc::compiler {

std::uint64_t splitmix64_mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t SplitMix64::next() {
  state_ += 0x9e3779b97f4a7c15ULL;
  return splitmix64_mix(state_);
}

double SplitMix64::uniform() {
  // 53 random bits times 2^-53: exact in double, identical everywhere.
  return static_cast<double>(next() >> 11) * 0x1.0p-53;
}

double SplitMix64::uniform(double lo, double hi) {
  return lo + (hi - lo) * uniform();
}

int SplitMix64::uniform_int(int lo, int hi) {
  const double span = static_cast<double>(hi) - lo + 1;
  const int k = static_cast<int>(std::floor(uniform() * span));
  return std::min(hi, lo + k);
}

SplitMix64 member_stream(std::uint64_t seed, int i) {
  return SplitMix64(splitmix64_mix(seed ^ splitmix64_mix(static_cast<std::uint64_t>(i) + 1)));
}

Vec3 Box::draw(SplitMix64& rng) const {
  // Separate statements: the order of the three draws must not depend on the compiler.
  const double px = x.draw(rng);
  const double py = y.draw(rng);
  const double pz = z.draw(rng);
  return Vec3(px, py, pz);
}

const char* to_string(TrajectoryKind kind) {
  switch (kind) {
    case TrajectoryKind::kCircle:
      return "circle";
    case TrajectoryKind::kLine:
      return "line";
    case TrajectoryKind::kPolynomial:
      return "polynomial";
    case TrajectoryKind::kRandomWaypoints:
      return "random_waypoints";
    case TrajectoryKind::kStep:
      return "step";
    case TrajectoryKind::kLemniscate:
      return "lemniscate";
    case TrajectoryKind::kCsv:
      return "csv";
    case TrajectoryKind::kStochastic:
      return "stochastic";
  }
  return "unknown";
}

TrajectoryFamily::TrajectoryFamily(TrajectoryFamilySpec spec) : spec_(std::move(spec)) {
  auto bad = [](const std::string& what) {
    throw std::invalid_argument(std::string("TrajectoryFamily: ") + what);
  };
  if (spec_.count < 1) bad("count must be at least 1");
  switch (spec_.kind) {
    case TrajectoryKind::kCsv:
      if (spec_.files.size() != static_cast<std::size_t>(spec_.count))
        bad("a csv family has one member per file");
      break;
    case TrajectoryKind::kPolynomial:
      if (spec_.polynomial_waypoints.size() < 2) bad("a polynomial needs 2 waypoints");
      if (!spec_.segment_times.empty() &&
          spec_.segment_times.size() + 1 != spec_.polynomial_waypoints.size())
        bad("a polynomial needs one segment time per segment");
      break;
    case TrajectoryKind::kRandomWaypoints:
      if (spec_.waypoints.lo < 2 || spec_.waypoints.hi < spec_.waypoints.lo)
        bad("random waypoints need a count range with 2 <= lo <= hi");
      break;
    case TrajectoryKind::kStep:
      if (spec_.steps.lo < 1 || spec_.steps.hi < spec_.steps.lo)
        bad("steps need a count range with 1 <= lo <= hi");
      break;
    case TrajectoryKind::kStochastic: {
      const StochasticSpec& q = spec_.stochastic;
      if (!(0 < q.speed_lo && q.speed_lo <= q.speed_hi) ||
          !(0 <= q.vertical_lo && q.vertical_lo <= q.vertical_hi) ||
          !(0 < q.band_lo && q.band_lo <= q.band_hi) ||
          !(1 <= q.components_lo && q.components_lo <= q.components_hi) ||
          !(q.max_acceleration > 0) || !(q.ramp > 0))
        bad("a stochastic family needs positive speed, band, max_acceleration and ramp, at "
            "least 1 component, and lo <= hi in each range");
      break;
    }
    default:
      break;
  }
}

std::unique_ptr<Trajectory> TrajectoryFamily::make(int i) const {
  return build(i, nullptr);
}

std::string TrajectoryFamily::describe(int i) const {
  std::string d;
  build(i, &d);
  return d;
}

std::unique_ptr<Trajectory> TrajectoryFamily::build(int i, std::string* description) const {
  if (i < 0 || i >= spec_.count)
    throw std::out_of_range("TrajectoryFamily: member " + std::to_string(i) + " of " +
                            std::to_string(spec_.count));
  const TrajectoryFamilySpec& s = spec_;
  SplitMix64 rng = member_stream(s.seed, i);
  std::ostringstream os;
  os.precision(4);
  os << to_string(s.kind) << "[" << i << "]";
  const char* yaw_name = s.yaw_mode == YawMode::kVelocity ? "velocity" : "constant";
  std::unique_ptr<Trajectory> traj;
  // Draws are separate statements so that their order is fixed (argument evaluation order
  // is not); changing this order changes every family built from a seed.
  switch (s.kind) {
    case TrajectoryKind::kCircle: {
      const double radius = s.radius.draw(rng);
      const double speed = s.speed.draw(rng);
      const double height = s.height.draw(rng);
      const double cx = s.center_x.draw(rng);
      const double cy = s.center_y.draw(rng);
      const double yaw = s.yaw.draw(rng);
      traj = std::make_unique<CircleTrajectory>(radius, speed, height, s.duration, cx, cy,
                                                s.yaw_mode, yaw);
      os << " radius=" << radius << " speed=" << speed << " height=" << height << " center=(" << cx
         << "," << cy << ") yaw=" << yaw_name;
      if (s.yaw_mode == YawMode::kConstant) os << " " << yaw;
      break;
    }
    case TrajectoryKind::kLemniscate: {
      const double size = s.size.draw(rng);
      const double period = s.period.draw(rng);
      const double height = s.height.draw(rng);
      const double cx = s.center_x.draw(rng);
      const double cy = s.center_y.draw(rng);
      const double yaw = s.yaw.draw(rng);
      traj = std::make_unique<LemniscateTrajectory>(size, period, height, s.duration, cx, cy,
                                                    s.yaw_mode, yaw);
      os << " size=" << size << " period=" << period << " height=" << height << " center=(" << cx
         << "," << cy << ") yaw=" << yaw_name;
      if (s.yaw_mode == YawMode::kConstant) os << " " << yaw;
      break;
    }
    case TrajectoryKind::kLine: {
      const double length = s.length.draw(rng);
      const double direction = s.direction.draw(rng);
      const double climb = s.climb.draw(rng);
      const double T = s.segment_time.draw(rng);
      const double height = s.height.draw(rng);
      const double cx = s.center_x.draw(rng);
      const double cy = s.center_y.draw(rng);
      const double yaw = s.yaw.draw(rng);
      const Vec3 delta(length * std::cos(direction), length * std::sin(direction), climb);
      traj = std::make_unique<BackAndForthLine>(Vec3(cx, cy, height), delta, T, s.duration, yaw);
      os << " length=" << length << " direction=" << direction << " climb=" << climb
         << " segment_time=" << T << " start=(" << cx << "," << cy << "," << height
         << ") yaw=" << yaw;
      break;
    }
    case TrajectoryKind::kPolynomial: {
      std::vector<Waypoint> w = s.polynomial_waypoints;
      for (Waypoint& wp : w) {
        for (int k = 0; k < 3; ++k) wp.p(k) += rng.uniform(-s.jitter, s.jitter);
      }
      if (s.segment_times.empty()) {
        traj = std::make_unique<PolynomialTrajectory>(
            fit_within_limits(w, s.max_speed, s.max_acceleration, s.duration));
      } else {
        traj = std::make_unique<PolynomialTrajectory>(w, s.segment_times, s.duration);
      }
      os << " waypoints=" << w.size() << " jitter=" << s.jitter << " flight=" << traj->duration()
         << "s";
      break;
    }
    case TrajectoryKind::kRandomWaypoints: {
      const int n = s.waypoints.draw(rng);
      std::vector<Waypoint> w(static_cast<std::size_t>(n));
      for (Waypoint& wp : w) {
        wp.p = s.box.draw(rng);
        wp.yaw = s.yaw.draw(rng);
      }
      auto poly = std::make_unique<PolynomialTrajectory>(
          fit_within_limits(w, s.max_speed, s.max_acceleration, s.duration));
      os << " waypoints=" << n << " max_speed=" << s.max_speed
         << " max_acceleration=" << s.max_acceleration << " flight=" << poly->duration() << "s";
      traj = std::move(poly);
      break;
    }
    case TrajectoryKind::kStep: {
      const int n = s.steps.draw(rng);
      std::vector<StepSetpoint> sp(static_cast<std::size_t>(n));
      double t = 0;
      for (StepSetpoint& p : sp) {
        p.t = t;
        p.p = s.box.draw(rng);
        p.yaw = s.yaw.draw(rng);
        t += s.hold.draw(rng);
      }
      traj = std::make_unique<StepTrajectory>(sp, std::max(t, s.duration));
      os << " steps=" << n << " flight=" << traj->duration() << "s";
      break;
    }
    case TrajectoryKind::kStochastic: {
      const double cx = s.center_x.draw(rng);
      const double cy = s.center_y.draw(rng);
      const double height = s.height.draw(rng);
      const double yaw = s.yaw.draw(rng);
      double speed = 0, scale = 1;
      traj = std::make_unique<StochasticTrajectory>(StochasticTrajectory::draw(
          s.stochastic, rng, Vec3(cx, cy, height), s.duration, yaw, &speed, &scale));
      os << " speed=" << speed << " scale=" << scale << " start=(" << cx << "," << cy << ","
         << height << ") yaw=" << yaw;
      break;
    }
    case TrajectoryKind::kCsv: {
      const std::string& file = s.files[static_cast<std::size_t>(i)];
      os << " " << file;
      if (description) {  // describing does not need the (possibly large) file
        *description = os.str();
        return nullptr;
      }
      traj = std::make_unique<CsvTrajectory>(CsvTrajectory::load(file, s.csv));
      break;
    }
  }
  if (s.recorded.enabled) {
    // A stream of its own: the member's shape is the same with and without the block.
    SplitMix64 noise = member_stream(s.seed ^ 0x7265636f72646564ULL, i);
    CsvOptions csv;
    csv.limits = s.limits;
    std::string what;
    try {
      traj =
          std::make_unique<CsvTrajectory>(record(*traj, s.recorded, noise, csv, os.str(), &what));
    } catch (const CsvError& e) {
      // A log past the family's limits (rows, step, magnitudes): a bad spec, not a bad file.
      throw std::invalid_argument(std::string("recorded log ") + e.what() +
                                  " (the family's 'recorded' rate or its 'limits' block)");
    }
    os << what;
  }
  if (traj->duration() > s.limits.max_duration) {
    std::ostringstream why;
    why << os.str() << " flies " << traj->duration() << " s, longer than the limit max_duration "
        << s.limits.max_duration << " s (a family's 'limits' block raises it)";
    throw std::invalid_argument(why.str());
  }
  if (description) *description = os.str();
  return traj;
}

}  // namespace epc::compiler
