#include "epc/compiler/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace epc::compiler {

CircleTrajectory::CircleTrajectory(double radius, double speed, double height, double duration,
                                   double cx, double cy)
    : radius_(radius),
      omega_(speed / radius),
      height_(height),
      duration_(duration),
      cx_(cx),
      cy_(cy) {}

CircleTrajectory::CircleTrajectory(double radius, double speed, double height, double duration,
                                   double cx, double cy, YawMode yaw_mode, double yaw)
    : CircleTrajectory(radius, speed, height, duration, cx, cy) {
  yaw_mode_ = yaw_mode;
  yaw_ = yaw;
}

ReferenceSample CircleTrajectory::sample(double t) const {
  const double th = omega_ * t, c = std::cos(th), s = std::sin(th);
  const double R = radius_, w = omega_;
  ReferenceSample r;
  r.p << cx_ + R * c, cy_ + R * s, height_;
  r.v << -R * w * s, R * w * c, 0;
  r.a << -R * w * w * c, -R * w * w * s, 0;
  r.j << R * w * w * w * s, -R * w * w * w * c, 0;
  r.s << R * w * w * w * w * c, R * w * w * w * w * s, 0;
  if (yaw_mode_ == YawMode::kVelocity) {
    // The velocity leads the radius by a quarter turn (lags it when flying clockwise); the
    // closed form keeps the angle continuous over any number of laps.
    r.yaw = th + (w >= 0 ? 0.5 : -0.5) * M_PI;
    r.yaw_rate = w;
  } else {
    r.yaw = yaw_;
  }
  return r;
}

void face_velocity(ReferenceSample& r) {
  // psi = atan2(vy, vx); with n = vx ay - vy ax and d = vx^2 + vy^2, psi' = n / d and
  // psi'' = (n' d - n d') / d^2 where n' = vx jy - vy jx (the a x a terms cancel).
  const double vx = r.v(0), vy = r.v(1), ax = r.a(0), ay = r.a(1);
  const double n = vx * ay - vy * ax, d = vx * vx + vy * vy;
  const double dn = vx * r.j(1) - vy * r.j(0), dd = 2 * (vx * ax + vy * ay);
  r.yaw = std::atan2(vy, vx);
  r.yaw_rate = n / d;
  r.yaw_acc = (dn * d - n * dd) / (d * d);
}

void rest_to_rest_7(double tau, double out[5]) {
  tau = std::clamp(tau, 0.0, 1.0);
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau, t6 = t5 * tau,
               t7 = t6 * tau;
  out[0] = 35 * t4 - 84 * t5 + 70 * t6 - 20 * t7;
  out[1] = 140 * t3 - 420 * t4 + 420 * t5 - 140 * t6;
  out[2] = 420 * t2 - 1680 * t3 + 2100 * t4 - 840 * t5;
  out[3] = 840 * tau - 5040 * t2 + 8400 * t3 - 4200 * t4;
  out[4] = 840 - 10080 * tau + 25200 * t2 - 16800 * t3;
}

BackAndForthLine::BackAndForthLine(const Vec3& start, const Vec3& delta, double segment_time,
                                   double duration, double yaw)
    : start_(start), delta_(delta), T_(segment_time), duration_(duration), yaw_(yaw) {}

ReferenceSample BackAndForthLine::sample(double t) const {
  const double period = 2 * T_;
  double local = std::fmod(std::max(t, 0.0), period);
  const bool back = local >= T_;
  if (back) local -= T_;
  double s[5];
  rest_to_rest_7(local / T_, s);
  const double sign = back ? -1.0 : 1.0;
  const Vec3 base = back ? Vec3(start_ + delta_) : start_;
  ReferenceSample r;
  r.p = base + sign * s[0] * delta_;
  r.v = sign * s[1] / T_ * delta_;
  r.a = sign * s[2] / (T_ * T_) * delta_;
  r.j = sign * s[3] / (T_ * T_ * T_) * delta_;
  r.s = sign * s[4] / (T_ * T_ * T_ * T_) * delta_;
  r.yaw = yaw_;
  return r;
}

LemniscateTrajectory::LemniscateTrajectory(double half_length, double period, double height,
                                           double duration, double cx, double cy, YawMode yaw_mode,
                                           double yaw)
    : a_(half_length),
      omega_(2 * M_PI / period),
      height_(height),
      duration_(duration),
      cx_(cx),
      cy_(cy),
      yaw_mode_(yaw_mode),
      yaw_(yaw) {}

ReferenceSample LemniscateTrajectory::sample(double t) const {
  const double w = omega_, W = 2 * w, b = 0.5 * a_;
  const double c1 = std::cos(w * t), s1 = std::sin(w * t);
  const double c2 = std::cos(W * t), s2 = std::sin(W * t);
  ReferenceSample r;
  r.p << cx_ + a_ * s1, cy_ + b * s2, height_;
  r.v << a_ * w * c1, b * W * c2, 0;
  r.a << -a_ * w * w * s1, -b * W * W * s2, 0;
  r.j << -a_ * w * w * w * c1, -b * W * W * W * c2, 0;
  r.s << a_ * w * w * w * w * s1, b * W * W * W * W * s2, 0;
  if (yaw_mode_ == YawMode::kVelocity) {
    face_velocity(r);
    // The continuous heading of this curve stays in [-5 pi / 4, pi / 4] (its extremes at
    // w t = 0 and w t = pi), so principal values above pi / 2 belong one turn lower.
    if (r.yaw > 0.5 * M_PI) r.yaw -= 2 * M_PI;
  } else {
    r.yaw = yaw_;
  }
  return r;
}

StepTrajectory::StepTrajectory(std::vector<StepSetpoint> setpoints, double duration)
    : setpoints_(std::move(setpoints)), duration_(duration) {
  if (setpoints_.empty() || setpoints_.front().t != 0.0)
    throw std::invalid_argument("StepTrajectory: the first setpoint must start at t = 0");
  for (std::size_t i = 1; i < setpoints_.size(); ++i)
    if (!(setpoints_[i].t > setpoints_[i - 1].t))
      throw std::invalid_argument("StepTrajectory: setpoint times must increase strictly");
}

ReferenceSample StepTrajectory::sample(double t) const {
  // The last setpoint whose time is <= t; before 0 the first.
  auto it = std::upper_bound(setpoints_.begin(), setpoints_.end(), t,
                             [](double x, const StepSetpoint& sp) { return x < sp.t; });
  const StepSetpoint& sp = it == setpoints_.begin() ? setpoints_.front() : *(it - 1);
  ReferenceSample r;
  r.p = sp.p;
  r.yaw = sp.yaw;
  return r;
}

}  // namespace epc::compiler
