#include "epc/compiler/sim/mixer.hpp"

#include <algorithm>
#include <stdexcept>

#include <Eigen/Dense>

namespace epc::compiler {

Mixer::Mixer(const ActuatorConfig& config) : config_(config) {
  const std::string err = config.validate();
  if (!err.empty()) throw std::invalid_argument("actuators: " + err);
  allocation_ = config.allocation();
  const Mat AAt = allocation_ * allocation_.transpose();
  pseudo_inverse_ = allocation_.transpose() * AAt.ldlt().solve(Mat::Identity(4, 4));
}

void Mixer::allocate(const Wrench& wrench, VecRef thrusts) const {
  const Index n = pseudo_inverse_.rows();
  for (Index i = 0; i < n; ++i) {
    double f = 0.0;
    for (Index k = 0; k < 4; ++k) f += pseudo_inverse_(i, k) * wrench(k);
    thrusts(i) = f;
  }
}

bool Mixer::mix(const Wrench& wrench, VecRef thrusts) const {
  const Index n = pseudo_inverse_.rows();
  const double lo = config_.min_thrust, hi = config_.max_thrust;
  const double tol = 1e-9 * hi;
  const Mat& P = pseudo_inverse_;
  // Per-rotor parts of the allocation: a_i F (collective), r_i (roll/pitch), y_i (yaw).
  auto share = [&](Index i) { return P(i, 0); };
  auto roll_pitch = [&](Index i) { return P(i, 1) * wrench(1) + P(i, 2) * wrench(2); };
  auto yaw = [&](Index i) { return P(i, 3) * wrench(3); };

  allocate(wrench, thrusts);
  bool inside = true;
  for (Index i = 0; i < n; ++i) inside = inside && thrusts(i) >= lo - tol && thrusts(i) <= hi + tol;
  if (inside) {
    thrusts = thrusts.cwiseMax(lo).cwiseMin(hi);
    return false;
  }

  // 1. Largest roll/pitch fraction s in [0, 1] for which some collective F' fits every rotor:
  //    max_i (lo - s r_i) / a_i <= min_j (hi - s r_j) / a_j, i.e. for every pair (i, j)
  //    s (r_j / a_j - r_i / a_i) <= hi / a_j - lo / a_i. The right side is >= 0 because
  //    ActuatorConfig::validate() guarantees that thrust alone fits, so s = 0 is feasible.
  double s = 1.0;
  for (Index i = 0; i < n; ++i) {
    for (Index j = 0; j < n; ++j) {
      const double c = roll_pitch(j) / share(j) - roll_pitch(i) / share(i);
      if (c > 0.0) s = std::min(s, (hi / share(j) - lo / share(i)) / c);
    }
  }
  s = std::max(s, 0.0);

  // 2. The collective thrust closest to the command that fits with s r.
  double f_lo = -INFINITY, f_hi = INFINITY;
  for (Index i = 0; i < n; ++i) {
    f_lo = std::max(f_lo, (lo - s * roll_pitch(i)) / share(i));
    f_hi = std::min(f_hi, (hi - s * roll_pitch(i)) / share(i));
  }
  const double collective = std::min(std::max(wrench(0), f_lo), f_hi);
  for (Index i = 0; i < n; ++i) thrusts(i) = share(i) * collective + s * roll_pitch(i);

  // 3. Largest yaw fraction in [0, 1] that keeps every rotor inside its limits.
  double s_yaw = 1.0;
  for (Index i = 0; i < n; ++i) {
    const double y = yaw(i);
    if (y > 0.0) s_yaw = std::min(s_yaw, (hi - thrusts(i)) / y);
    if (y < 0.0) s_yaw = std::min(s_yaw, (lo - thrusts(i)) / y);
  }
  s_yaw = std::max(s_yaw, 0.0);
  for (Index i = 0; i < n; ++i) thrusts(i) += s_yaw * yaw(i);
  // The searches are exact up to rounding; the clip removes the last ulps.
  thrusts = thrusts.cwiseMax(lo).cwiseMin(hi);
  return true;
}

Wrench Mixer::wrench(ConstVecRef thrusts) const {
  Wrench w = Wrench::Zero();
  for (Index i = 0; i < allocation_.cols(); ++i)
    for (Index k = 0; k < 4; ++k) w(k) += allocation_(k, i) * thrusts(i);
  return w;
}

}  // namespace epc::compiler
