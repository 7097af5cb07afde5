#include "trajectory_yaml.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "epc/io/output_file.hpp"

namespace epc::compiler {
namespace {

// More members than this in one family is a typo (or an attempt to exhaust memory).
constexpr int kMaxFamilyCount = 100000;

enum class Sign { kAny, kPositive, kNonNegative };

bool satisfies(double v, Sign sign) {
  return sign == Sign::kAny || (sign == Sign::kPositive ? v > 0 : v >= 0);
}

const char* sign_words(Sign sign) {
  return sign == Sign::kPositive ? "positive "
                                 : (sign == Sign::kNonNegative ? "non-negative " : "");
}

// A number (fixed) or [lo, hi].
Range read_range(const YamlReader& r, const char* key, Range fallback, Sign sign) {
  if (!r.has(key)) return fallback;
  const YamlReader v = r.at(key);
  const std::string expected = std::string("a ") + sign_words(sign) +
                               "number or a [lo, hi] range of " + sign_words(sign) +
                               "numbers with lo <= hi";
  Range out;
  if (v.is_sequence()) {
    if (v.size() != 2) v.fail(expected);
    out = {v.at(std::size_t{0}).as_double(), v.at(std::size_t{1}).as_double()};
  } else {
    out = Range::fixed(v.as_double());
  }
  if (!(out.lo <= out.hi) || !satisfies(out.lo, sign) || !satisfies(out.hi, sign)) v.fail(expected);
  return out;
}

IntRange read_int_range(const YamlReader& r, const char* key, IntRange fallback, int least) {
  if (!r.has(key)) return fallback;
  const YamlReader v = r.at(key);
  const std::string expected =
      "an integer >= " + std::to_string(least) + " or a [lo, hi] range of them with lo <= hi";
  IntRange out;
  if (v.is_sequence()) {
    if (v.size() != 2) v.fail(expected);
    out = {v.at(std::size_t{0}).as_int(), v.at(std::size_t{1}).as_int()};
  } else {
    out.lo = out.hi = v.as_int();
  }
  if (out.lo < least || out.hi < out.lo) v.fail(expected);
  return out;
}

double read_number(const YamlReader& r, const char* key, double fallback, Sign sign) {
  if (!r.has(key)) return fallback;
  const YamlReader v = r.at(key);
  const double x = v.as_double();
  if (!satisfies(x, sign)) v.fail(std::string("a ") + sign_words(sign) + "number");
  return x;
}

Box read_box(const YamlReader& r, const Box& fallback) {
  if (!r.has("box")) return fallback;
  const YamlReader b = r.at("box");
  b.allow_only({"x", "y", "z"});
  Box box;
  box.x = read_range(b, "x", fallback.x, Sign::kAny);
  box.y = read_range(b, "y", fallback.y, Sign::kAny);
  box.z = read_range(b, "z", fallback.z, Sign::kAny);
  return box;
}

YawMode read_yaw_mode(const YamlReader& r) {
  if (!r.has("yaw_mode")) return YawMode::kConstant;
  const YamlReader v = r.at("yaw_mode");
  const std::string s = v.as_string();
  if (s == "constant") return YawMode::kConstant;
  if (s == "velocity") return YawMode::kVelocity;
  v.fail("'constant' or 'velocity'");
}

// The `limits:` block of a family (ReferenceLimits; docs/trajectories.md, "Limits").
ReferenceLimits read_limits(const YamlReader& f) {
  ReferenceLimits l;
  if (!f.has("limits")) return l;
  const YamlReader r = f.at("limits");
  r.allow_only({"max_duration", "max_samples", "min_step", "max_step", "max_position", "max_yaw",
                "max_speed", "max_acceleration"});
  l.max_duration = read_number(r, "max_duration", l.max_duration, Sign::kPositive);
  if (r.has("max_samples")) {
    const YamlReader v = r.at("max_samples");
    l.max_samples = v.as_int();
    if (l.max_samples < 4) v.fail("an integer >= 4");
  }
  l.min_step = read_number(r, "min_step", l.min_step, Sign::kPositive);
  l.max_step = read_number(r, "max_step", l.max_step, Sign::kPositive);
  if (!(l.min_step <= l.max_step)) r.fail("min_step <= max_step");
  l.max_position = read_number(r, "max_position", l.max_position, Sign::kPositive);
  l.max_yaw = read_number(r, "max_yaw", l.max_yaw, Sign::kPositive);
  l.max_speed = read_number(r, "max_speed", l.max_speed, Sign::kPositive);
  l.max_acceleration = read_number(r, "max_acceleration", l.max_acceleration, Sign::kPositive);
  return l;
}

// The keys of a stochastic family (StochasticSpec; docs/trajectories.md).
void read_stochastic(const YamlReader& f, StochasticSpec& q) {
  const Range speed = read_range(f, "speed", {q.speed_lo, q.speed_hi}, Sign::kPositive);
  const Range vertical =
      read_range(f, "vertical_speed", {q.vertical_lo, q.vertical_hi}, Sign::kNonNegative);
  const Range band = read_range(f, "band", {q.band_lo, q.band_hi}, Sign::kPositive);
  const IntRange comps = read_int_range(f, "components", {q.components_lo, q.components_hi}, 1);
  q.speed_lo = speed.lo;
  q.speed_hi = speed.hi;
  q.vertical_lo = vertical.lo;
  q.vertical_hi = vertical.hi;
  q.band_lo = band.lo;
  q.band_hi = band.hi;
  q.components_lo = comps.lo;
  q.components_hi = comps.hi;
  q.max_acceleration = read_number(f, "max_acceleration", q.max_acceleration, Sign::kPositive);
  q.ramp = read_number(f, "ramp", q.ramp, Sign::kPositive);
}

// The `recorded:` block of a non-csv family (RecordedSpec; docs/trajectories.md).
RecordedSpec read_recorded(const YamlReader& r) {
  if (!r.is_map()) r.fail("a mapping with rate, position_noise and yaw_noise");
  r.allow_only({"rate", "position_noise", "yaw_noise"});
  RecordedSpec q;
  q.enabled = true;
  const Range rate = read_range(r, "rate", {q.rate_lo, q.rate_hi}, Sign::kPositive);
  const Range noise = read_range(r, "position_noise", {q.position_noise_lo, q.position_noise_hi},
                                 Sign::kNonNegative);
  const Range yaw =
      read_range(r, "yaw_noise", {q.yaw_noise_lo, q.yaw_noise_hi}, Sign::kNonNegative);
  // Below 1 Hz a log no longer samples a multirotor's motion (and a short flight would
  // have fewer than the 4 rows the CSV import needs).
  if (rate.lo < 1) r.at("rate").fail("a rate of at least 1 Hz");
  q.rate_lo = rate.lo;
  q.rate_hi = rate.hi;
  q.position_noise_lo = noise.lo;
  q.position_noise_hi = noise.hi;
  q.yaw_noise_lo = yaw.lo;
  q.yaw_noise_hi = yaw.hi;
  return q;
}

std::string normalized_path_from(const std::string& base_dir, const std::string& file) {
  return std::filesystem::path(path_from(base_dir, file)).lexically_normal().string();
}

TrajectoryKind read_kind(const YamlReader& f) {
  const YamlReader v = f.at("family");
  const std::string s = v.as_string();
  for (TrajectoryKind k :
       {TrajectoryKind::kCircle, TrajectoryKind::kLine, TrajectoryKind::kPolynomial,
        TrajectoryKind::kRandomWaypoints, TrajectoryKind::kStep, TrajectoryKind::kLemniscate,
        TrajectoryKind::kCsv, TrajectoryKind::kStochastic})
    if (s == to_string(k)) return k;
  v.fail("one of circle, line, polynomial, random_waypoints, step, lemniscate, csv, stochastic");
}

TrajectoryFamilySpec read_family(const YamlReader& f, const std::string& base_dir) {
  if (!f.is_map()) f.fail("a mapping with a 'family' key");
  TrajectoryFamilySpec s;
  s.kind = read_kind(f);
  switch (s.kind) {
    case TrajectoryKind::kCircle:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "radius", "speed",
                    "height", "center_x", "center_y", "yaw_mode", "yaw"});
      break;
    case TrajectoryKind::kLemniscate:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "size", "period",
                    "height", "center_x", "center_y", "yaw_mode", "yaw"});
      break;
    case TrajectoryKind::kLine:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "length",
                    "direction", "climb", "segment_time", "start_x", "start_y", "height", "yaw"});
      break;
    case TrajectoryKind::kRandomWaypoints:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "waypoints", "box",
                    "max_speed", "max_acceleration", "yaw"});
      break;
    case TrajectoryKind::kStep:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "steps", "box",
                    "hold", "yaw"});
      break;
    case TrajectoryKind::kPolynomial:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "waypoints",
                    "segment_times", "max_speed", "max_acceleration", "jitter"});
      break;
    case TrajectoryKind::kCsv:
      f.allow_only({"family", "limits", "files", "cutoff_hz"});
      break;
    case TrajectoryKind::kStochastic:
      f.allow_only({"family", "limits", "recorded", "count", "seed", "duration", "speed",
                    "vertical_speed", "band", "components", "max_acceleration", "ramp", "center_x",
                    "center_y", "height", "yaw"});
      break;
  }

  s.limits = read_limits(f);
  if (s.kind == TrajectoryKind::kCsv) {
    s.csv.limits = s.limits;
    const YamlReader files = f.at("files");
    if (!files.is_sequence() || files.size() == 0) files.fail("a non-empty list of CSV files");
    for (std::size_t k = 0; k < files.size(); ++k) {
      const YamlReader name = files.at(k);
      const std::string path = normalized_path_from(base_dir, name.as_string());
      if (const std::string bad = io::check_input_file(path); !bad.empty())
        name.fail("a readable CSV file ('" + path + "' " + bad + ")");
      s.files.push_back(path);
    }
    s.count = static_cast<int>(s.files.size());
    s.csv.cutoff_hz = read_number(f, "cutoff_hz", 0, Sign::kPositive);
    return s;
  }

  if (f.has("count")) {
    s.count = f.at("count").as_int();
    if (s.count < 1 || s.count > kMaxFamilyCount)
      f.at("count").fail("a positive integer of at most " + std::to_string(kMaxFamilyCount));
  }
  if (f.has("seed")) {
    const YamlReader v = f.at("seed");
    if (!v.node().IsScalar() || v.as_string().empty() || v.as_string()[0] == '-')
      v.fail("a non-negative integer");
    try {
      s.seed = v.node().as<std::uint64_t>();
    } catch (const YAML::Exception&) {
      v.fail("a non-negative integer");
    }
  }
  s.duration = read_number(f, "duration", s.duration, Sign::kPositive);
  if (!(s.duration <= s.limits.max_duration))
    f.at("duration")
        .fail("a flight of at most " + format_number(s.limits.max_duration) +
              " s (limits.max_duration)");
  s.yaw_mode = read_yaw_mode(f);
  s.yaw = read_range(f, "yaw", s.yaw, Sign::kAny);
  s.height = read_range(f, "height", s.height, Sign::kAny);
  s.center_x = read_range(f, s.kind == TrajectoryKind::kLine ? "start_x" : "center_x", s.center_x,
                          Sign::kAny);
  s.center_y = read_range(f, s.kind == TrajectoryKind::kLine ? "start_y" : "center_y", s.center_y,
                          Sign::kAny);
  s.radius = read_range(f, "radius", s.radius, Sign::kPositive);
  s.speed = read_range(f, "speed", s.speed, Sign::kPositive);
  s.size = read_range(f, "size", s.size, Sign::kPositive);
  s.period = read_range(f, "period", s.period, Sign::kPositive);
  s.length = read_range(f, "length", s.length, Sign::kPositive);
  s.direction = read_range(f, "direction", s.direction, Sign::kAny);
  s.climb = read_range(f, "climb", s.climb, Sign::kAny);
  s.segment_time = read_range(f, "segment_time", s.segment_time, Sign::kPositive);
  s.hold = read_range(f, "hold", s.hold, Sign::kPositive);
  s.steps = read_int_range(f, "steps", s.steps, 1);
  s.box = read_box(f, s.box);
  s.max_speed = read_number(f, "max_speed", s.max_speed, Sign::kPositive);
  s.max_acceleration = read_number(f, "max_acceleration", s.max_acceleration, Sign::kPositive);
  s.jitter = read_number(f, "jitter", s.jitter, Sign::kNonNegative);

  if (s.kind == TrajectoryKind::kStochastic) read_stochastic(f, s.stochastic);
  if (f.has("recorded")) s.recorded = read_recorded(f.at("recorded"));
  if (s.kind == TrajectoryKind::kRandomWaypoints) {
    s.waypoints = read_int_range(f, "waypoints", s.waypoints, 2);
  } else if (s.kind == TrajectoryKind::kPolynomial) {
    const YamlReader w = f.at("waypoints");
    if (!w.is_sequence() || w.size() < 2) w.fail("a list of at least 2 waypoints");
    for (std::size_t k = 0; k < w.size(); ++k) {
      const YamlReader wk = w.at(k);
      if (!wk.is_sequence() || (wk.size() != 3 && wk.size() != 4))
        wk.fail("a waypoint [x, y, z] or [x, y, z, yaw]");
      const Vec v = wk.as_vector();
      Waypoint wp;
      wp.p = v.head<3>();
      if (v.size() == 4) wp.yaw = v(3);
      s.polynomial_waypoints.push_back(wp);
    }
    if (f.has("segment_times")) {
      const YamlReader t = f.at("segment_times");
      const Vec times = t.as_vector(static_cast<int>(w.size()) - 1);
      for (Index k = 0; k < times.size(); ++k) {
        if (!(times(k) > 0)) t.at(static_cast<std::size_t>(k)).fail("a positive time [s]");
        s.segment_times.push_back(times(k));
      }
    }
  }
  return s;
}

}  // namespace

std::vector<TrajectoryFamily> load_trajectory_families(const YamlReader& seq,
                                                       const std::string& base_dir) {
  if (!seq.is_sequence()) seq.fail("a list of trajectory families");
  std::vector<TrajectoryFamily> out;
  for (std::size_t i = 0; i < seq.size(); ++i) {
    const YamlReader f = seq.at(i);
    try {
      out.emplace_back(read_family(f, base_dir));
      // Planned kinds may fly longer than `duration` (their plan sets the length): each
      // member is planned once here, so that one past limits.max_duration fails now, not
      // hours into a build. csv members are read by the build's own check.
      const TrajectoryKind k = out.back().spec().kind;
      // Recorded-style members are made once too: their log must pass the CSV limits.
      if (k == TrajectoryKind::kPolynomial || k == TrajectoryKind::kRandomWaypoints ||
          k == TrajectoryKind::kStep || out.back().spec().recorded.enabled)
        for (int m = 0; m < out.back().count(); ++m) out.back().describe(m);
    } catch (const std::invalid_argument& e) {
      std::ostringstream os;
      os << f.file() << ":" << f.line() << ": key '" << f.key() << "': " << e.what();
      throw ConfigError(os.str());
    }
  }
  return out;
}

}  // namespace epc::compiler
