#include "epc/compiler/trajectory.hpp"

#include <algorithm>
#include <cmath>

namespace epc::compiler {

CircleTrajectory::CircleTrajectory(double radius, double speed, double height, double duration,
                                   double cx, double cy)
    : radius_(radius),
      omega_(speed / radius),
      height_(height),
      duration_(duration),
      cx_(cx),
      cy_(cy) {}

ReferenceSample CircleTrajectory::sample(double t) const {
  const double th = omega_ * t, c = std::cos(th), s = std::sin(th);
  const double R = radius_, w = omega_;
  ReferenceSample r;
  r.p << cx_ + R * c, cy_ + R * s, height_;
  r.v << -R * w * s, R * w * c, 0;
  r.a << -R * w * w * c, -R * w * w * s, 0;
  r.j << R * w * w * w * s, -R * w * w * w * c, 0;
  r.s << R * w * w * w * w * c, R * w * w * w * w * s, 0;
  return r;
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
                                   double duration)
    : start_(start), delta_(delta), T_(segment_time), duration_(duration) {}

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
  return r;
}

}  // namespace epc::compiler
