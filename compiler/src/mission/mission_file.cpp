// The mission file (docs/mission.md): a build config for the vehicle, problem and plant, the
// manager's limits, and the planner's events with their times. Everything is checked here,
// before any flight, and every refusal names the file, the line and the key.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include "../yaml_reader.hpp"
#include "epc/compiler/mission/mission.hpp"

namespace epc::compiler {
namespace {

using flight::EventKind;
using flight::MotionEvent;
using flight::PolynomialPiece;

[[noreturn]] void fail_at(const YamlReader& r, const std::string& why) {
  throw ConfigError(r.file() + ":" + std::to_string(r.line()) + ": key '" + r.key() + "': " + why);
}

Vec3 vec3(const YamlReader& r) {
  const Vec v = r.as_vector(3);
  return Vec3(v(0), v(1), v(2));
}

double positive(const YamlReader& r) {
  const double v = r.as_double();
  if (!(v > 0.0)) r.fail("a positive number");
  return v;
}

// A rest-to-rest minimum-jerk leg from a to b (s = 10 tau^3 - 15 tau^4 + 6 tau^5): its peak
// speed is 1.875 d / T and its peak acceleration 5.774 d / T^2 per axis, so T is the shortest
// that keeps both within the manager's connector limits (5 % margin), at least 0.5 s.
PolynomialPiece min_jerk(const Vec3& a, double yaw_a, const Vec3& b, double yaw_b,
                         const flight::ConnectorLimits& lim) {
  const double d = (b - a).cwiseAbs().maxCoeff(), dyaw = std::abs(yaw_b - yaw_a);
  double T = std::max({0.5, 1.875 * d / lim.max_speed, std::sqrt(5.774 * d / lim.max_acceleration),
                       1.875 * dyaw / lim.max_yaw_rate});
  T *= 1.05;
  PolynomialPiece p;
  p.duration = T;
  for (int i = 0; i < 4; ++i) {
    const double from = i < 3 ? a(i) : yaw_a, delta = (i < 3 ? b(i) : yaw_b) - from;
    p.coefficients[i][0] = from;
    p.coefficients[i][3] = 10.0 * delta / (T * T * T);
    p.coefficients[i][4] = -15.0 * delta / (T * T * T * T);
    p.coefficients[i][5] = 6.0 * delta / (T * T * T * T * T);
  }
  return p;
}

PolynomialPiece dwell(const Vec3& p, double yaw, double duration) {
  PolynomialPiece piece;
  piece.duration = duration;
  for (int i = 0; i < 3; ++i) piece.coefficients[i][0] = p(i);
  piece.coefficients[3][0] = yaw;
  return piece;
}

MotionEvent base(EventKind kind) {
  MotionEvent e;
  e.kind = kind;
  return e;
}

MissionEvent read_event(const YamlReader& r, const flight::MotionConfig& motion) {
  MissionEvent m;
  m.at = r.at("at").as_double();
  if (m.at < 0.0) r.at("at").fail("a time >= 0 s");
  const YamlReader kind = r.at("kind");
  m.kind = kind.as_string();
  if (r.has("expect")) {
    m.expect = r.at("expect").as_string();
    if (m.expect != "accepted" && m.expect != "refused") r.at("expect").fail("accepted or refused");
  }
  auto yaw = [&r] { return r.has("yaw") ? r.at("yaw").as_double() : 0.0; };
  if (m.kind == "takeoff" || m.kind == "hold") {
    r.allow_only({"at", "kind", "expect", "target", "yaw"});
    MotionEvent e = base(m.kind == "takeoff" ? EventKind::kTakeoff : EventKind::kHold);
    e.target = vec3(r.at("target"));
    e.yaw = yaw();
    m.posts.push_back(e);
  } else if (m.kind == "step") {
    r.allow_only({"at", "kind", "expect", "target", "yaw", "duration"});
    MotionEvent e = base(EventKind::kStep);
    e.target = vec3(r.at("target"));
    e.yaw = yaw();
    e.duration = r.has("duration") ? positive(r.at("duration")) : 0.0;
    m.posts.push_back(e);
  } else if (m.kind == "land" || m.kind == "emergency" || m.kind == "reset") {
    r.allow_only({"at", "kind", "expect"});
    m.posts.push_back(base(m.kind == "land"        ? EventKind::kLand
                           : m.kind == "emergency" ? EventKind::kEmergency
                                                   : EventKind::kReset));
  } else if (m.kind == "trajectory") {
    // One polynomial piece, channel = sum_k c[k] tau^k over [0, duration] (world frame).
    r.allow_only({"at", "kind", "expect", "duration", "x", "y", "z", "yaw"});
    MotionEvent e = base(EventKind::kTrajectory);
    e.piece.duration = positive(r.at("duration"));
    const char* channels[] = {"x", "y", "z", "yaw"};
    for (int i = 0; i < 4; ++i) {
      if (i == 3 && !r.has("yaw")) continue;
      const YamlReader c = r.at(channels[i]);
      const Vec v = c.as_vector();
      if (v.size() < 1 || v.size() > 8) c.fail("1 to 8 coefficients (degree <= 7)");
      for (Index k = 0; k < v.size(); ++k) e.piece.coefficients[i][k] = v(k);
    }
    m.posts.push_back(e);
  } else if (m.kind == "waypoints") {
    // Flown as trajectory pieces: the manager's connector reaches the first point, then a
    // dwell at each point (at least 0.1 s) and a rest-to-rest minimum-jerk leg to the next,
    // within the manager's connector limits.
    r.allow_only({"at", "kind", "expect", "points"});
    const YamlReader pts = r.at("points");
    if (pts.size() < 1) pts.fail("at least one point");
    Vec3 prev = Vec3::Zero();
    double prev_yaw = 0.0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const YamlReader w = pts.at(i);
      w.allow_only({"p", "yaw", "dwell"});
      const Vec3 p = vec3(w.at("p"));
      const double wy = w.has("yaw") ? w.at("yaw").as_double() : 0.0;
      const double dw = w.has("dwell") ? w.at("dwell").as_double() : 0.0;
      if (dw < 0.0) w.at("dwell").fail("a dwell >= 0 s");
      MotionEvent e = base(EventKind::kTrajectory);
      if (i > 0) {
        e.piece = min_jerk(prev, prev_yaw, p, wy, motion.limits);
        m.posts.push_back(e);
      }
      e.piece = dwell(p, wy, std::max(dw, 0.1));
      m.posts.push_back(e);
      prev = p;
      prev_yaw = wy;
    }
    if (static_cast<int>(m.posts.size()) > motion.trajectory_capacity / 2)
      pts.fail("at most " + std::to_string(motion.trajectory_capacity / 4) +
               " points (each leg and dwell takes room in the trajectory manager)");
  } else if (m.kind == "estimate_dropout") {
    // A fault the mission injects on purpose: the estimator stops publishing for `duration`.
    r.allow_only({"at", "kind", "expect", "duration"});
    m.dropout = positive(r.at("duration"));
  } else {
    kind.fail(
        "one of takeoff, hold, trajectory, waypoints, step, land, emergency, reset, "
        "estimate_dropout");
  }
  return m;
}

void read_motion(const YamlReader& r, MissionSpec& s) {
  r.allow_only({"ground_z", "fence_min", "fence_max", "max_speed", "max_acceleration",
                "max_yaw_rate", "takeoff_timeout", "land_timeout", "estimate_timeout",
                "step_duration", "touchdown_height", "touchdown_speed", "blind_acceleration"});
  flight::MotionConfig& c = s.motion;
  if (r.has("ground_z")) c.ground_z = r.at("ground_z").as_double();
  if (r.has("fence_min")) c.fence_min = vec3(r.at("fence_min"));
  if (r.has("fence_max")) c.fence_max = vec3(r.at("fence_max"));
  if (!(c.fence_min.array() < c.fence_max.array()).all())
    fail_at(r, "fence_min must lie below fence_max on every axis");
  if (r.has("max_speed")) c.limits.max_speed = positive(r.at("max_speed"));
  if (r.has("max_acceleration")) c.limits.max_acceleration = positive(r.at("max_acceleration"));
  if (r.has("max_yaw_rate")) c.limits.max_yaw_rate = positive(r.at("max_yaw_rate"));
  if (r.has("takeoff_timeout")) c.takeoff_timeout = positive(r.at("takeoff_timeout"));
  if (r.has("land_timeout")) c.land_timeout = positive(r.at("land_timeout"));
  if (r.has("estimate_timeout")) c.estimate_timeout = positive(r.at("estimate_timeout"));
  if (r.has("step_duration")) c.step_duration = positive(r.at("step_duration"));
  if (r.has("touchdown_height")) c.touchdown_height = positive(r.at("touchdown_height"));
  if (r.has("touchdown_speed")) c.touchdown_speed = positive(r.at("touchdown_speed"));
  if (r.has("blind_acceleration")) s.blind_acceleration = vec3(r.at("blind_acceleration"));
}

}  // namespace

MissionSpec load_mission(const std::string& path) {
  const YamlReader root = YamlReader::load(path);
  root.allow_only(
      {"title", "config", "duration", "seed", "start", "start_yaw", "motion", "events"});
  MissionSpec s;
  s.file = path;
  const std::string dir = std::filesystem::path(path).parent_path().string();
  s.title = root.has("title") ? root.at("title").as_string() : "";
  s.config_file = root.at("config").as_file(dir);
  s.duration = positive(root.at("duration"));
  if (s.duration > 600.0) root.at("duration").fail("at most 600 s");
  if (root.has("seed")) {
    const int seed = root.at("seed").as_int();
    if (seed < 0) root.at("seed").fail("a seed >= 0");
    s.seed = static_cast<std::uint64_t>(seed);
  }
  if (root.has("motion")) read_motion(root.at("motion"), s);
  if (root.has("start")) s.start = vec3(root.at("start"));
  if (root.has("start_yaw")) s.start_yaw = root.at("start_yaw").as_double();
  if (std::abs(s.start(2) - s.motion.ground_z) > s.motion.ground_tolerance)
    root.at(root.has("start") ? "start" : "motion").fail("a start on the ground (motion.ground_z)");
  const YamlReader events = root.at("events");
  if (events.size() < 1) events.fail("at least one event");
  for (std::size_t i = 0; i < events.size(); ++i) {
    const YamlReader e = events.at(i);
    MissionEvent m = read_event(e, s.motion);
    if (!s.events.empty() && m.at < s.events.back().at)
      e.at("at").fail("a time at or after the previous event's (" +
                      format_number(s.events.back().at) + " s)");
    if (m.at >= s.duration)
      e.at("at").fail("a time before the mission's duration (" + format_number(s.duration) + " s)");
    for (std::size_t j = 0; j < m.posts.size(); ++j)
      m.posts[j].id = static_cast<std::uint32_t>((i + 1) * 1000 + j);
    s.events.push_back(std::move(m));
  }
  return s;
}

}  // namespace epc::compiler
