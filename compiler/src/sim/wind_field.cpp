#include "epc/compiler/sim/wind_field.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace epc::compiler {
namespace {

bool finite_at_least_zero(double v) {
  return std::isfinite(v) && v >= 0.0;
}

std::string need(const char* field, const char* expected, double got) {
  std::ostringstream os;
  os << "wind." << field << " must be " << expected << ", got " << got;
  return os.str();
}

}  // namespace

std::string WindConfig::validate() const {
  if (!std::isfinite(heading)) return need("heading", "a finite angle in rad", heading);
  if (!finite_at_least_zero(fan_distance))
    return need("fan_distance", "a finite distance >= 0 in m", fan_distance);
  if (!finite_at_least_zero(v_max)) return need("v_max", "a finite speed >= 0 in m/s", v_max);
  if (!finite_at_least_zero(v_min)) return need("v_min", "a finite speed >= 0 in m/s", v_min);
  if (v_min > v_max) {
    std::ostringstream os;
    os << "wind.v_min must not exceed wind.v_max (the wind slows with distance from the fans), "
          "got v_min "
       << v_min << " > v_max " << v_max;
    return os.str();
  }
  if (!finite_at_least_zero(d_c)) return need("d_c", "a finite distance >= 0 in m", d_c);
  if (!(std::isfinite(d_f) && d_f > d_c)) {
    std::ostringstream os;
    os << "wind.d_f must be a finite distance in m greater than wind.d_c (" << d_c << "), got "
       << d_f;
    return os.str();
  }
  if (!finite_at_least_zero(noise_std))
    return need("noise_std", "a finite standard deviation >= 0 in m/s", noise_std);
  for (int i = 0; i < 3; ++i) {
    if (!finite_at_least_zero(drag(i))) {
      std::ostringstream os;
      os << "wind.drag[" << i << "] must be a finite drag coefficient >= 0 in N s/m, got "
         << drag(i);
      return os.str();
    }
  }
  return {};
}

WindField::WindField(const WindConfig& config) : config_(config) {
  const std::string error = config.validate();
  if (!error.empty()) throw std::invalid_argument(error);
  const double h = config.heading;
  direction_ = Vec3(std::cos(h), std::sin(h), 0.0);
  // Eq. 4.4: the fans stand upwind, d_b from the origin against the heading.
  fan_point_ =
      Vec3(config.fan_distance * std::cos(h - kPi), config.fan_distance * std::sin(h - kPi), 0.0);
  // Eq. 4.6: the line through (d_c, v_max) and (d_f, v_min).
  slope_ = (config.v_min - config.v_max) / (config.d_f - config.d_c);
  intercept_ = config.v_max - config.d_c * slope_;
}

double WindField::signed_distance(const Vec3& p) const {
  // The component along the heading of the offset from the fan line; the component along
  // the line (direction of eq. 4.5) does not change the distance.
  return (p.x() - fan_point_.x()) * direction_.x() + (p.y() - fan_point_.y()) * direction_.y();
}

double WindField::speed_at_distance(double d) const {
  // Eq. 4.10 on the signed distance: behind the fans d < 0 <= d_c, so v_max.
  if (d < config_.d_c) return config_.v_max;
  if (d < config_.d_f) return slope_ * d + intercept_;
  return config_.v_min;
}

Vec3 WindField::mean_velocity(const Vec3& p) const {
  return speed_at_distance(signed_distance(p)) * direction_;
}

Vec3 WindField::velocity(const Vec3& p, GaussianNoise& rng) const {
  Vec3 w = mean_velocity(p);
  // Eq. 4.11: v_sigma times a standard normal per axis, drawn x, y, z for reproducibility.
  const double s = config_.noise_std;
  const double nx = rng.sample(s);
  const double ny = rng.sample(s);
  const double nz = rng.sample(s);
  w += Vec3(nx, ny, nz);
  return w;
}

Vec3 WindField::drag_acceleration(const Mat3& R_world_from_body, const Vec3& v, const Vec3& wind,
                                  const Vec3& drag, double mass) {
  // Eq. 4.12: airspeed in the body frame, damped per body axis, rotated back to the world.
  const Vec3 v_rel_body = R_world_from_body.transpose() * (v - wind);
  const Vec3 force_body = -drag.cwiseProduct(v_rel_body);
  return R_world_from_body * force_body / mass;
}

}  // namespace epc::compiler
