#include "epc/compiler/trajectory_stochastic.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {
namespace {

// Degree-9 smoothstep: 0 at x = 0, 1 at x = 1, derivatives 1 to 4 zero at both ends, so
// the ramped motion starts at rest with zero acceleration, jerk and snap and joins the
// multisine with continuous snap.
constexpr double kRamp[10] = {0, 0, 0, 0, 0, 126, -420, 540, -315, 70};

// d^k/dx^k of the smoothstep at x in [0, 1] (clamped outside).
double ramp_derivative(double x, int k) {
  if (x >= 1) return k == 0 ? 1.0 : 0.0;
  if (x <= 0) return 0.0;
  double sum = 0;
  for (int n = 9; n >= k; --n) {
    double c = kRamp[n];
    for (int m = 0; m < k; ++m) c *= n - m;
    sum = sum * x + c;
  }
  // Horner above ran over n = 9..k with powers x^(n-k).
  return sum;
}

constexpr double kBinomial[5][5] = {
    {1, 0, 0, 0, 0}, {1, 1, 0, 0, 0}, {1, 2, 1, 0, 0}, {1, 3, 3, 1, 0}, {1, 4, 6, 4, 1}};

}  // namespace

StochasticTrajectory::StochasticTrajectory(const Vec3& start,
                                           std::array<std::vector<Component>, 3> axes, double ramp,
                                           double duration, double yaw)
    : start_(start), axes_(std::move(axes)), ramp_(ramp), duration_(duration), yaw_(yaw) {
  if (!(ramp_ > 0) || !(duration_ > 0))
    throw std::invalid_argument("StochasticTrajectory: ramp and duration must be positive");
}

void StochasticTrajectory::motion(double t, std::array<Vec3, 5>& d) const {
  // g = q - q(0) and its derivatives; q^(m) of A sin(w t + phi) cycles through
  // sin, cos, -sin, -cos with the factor w^m.
  std::array<Vec3, 5> g;
  for (Vec3& v : g) v.setZero();
  for (int axis = 0; axis < 3; ++axis) {
    for (const Component& c : axes_[static_cast<std::size_t>(axis)]) {
      const double arg = c.omega * t + c.phase;
      const double s = std::sin(arg), co = std::cos(arg);
      const double w = c.omega;
      g[0](axis) += c.amplitude * (s - std::sin(c.phase));
      g[1](axis) += c.amplitude * w * co;
      g[2](axis) -= c.amplitude * w * w * s;
      g[3](axis) -= c.amplitude * w * w * w * co;
      g[4](axis) += c.amplitude * w * w * w * w * s;
    }
  }
  // Leibniz: (e g)^(n) = sum_k C(n, k) e^(k) g^(n-k), with e^(k)(t) = e^(k)(x) / ramp^k.
  double e[5];
  const double x = std::max(0.0, t) / ramp_;
  for (int k = 0; k < 5; ++k) e[k] = ramp_derivative(x, k) / std::pow(ramp_, k);
  for (int n = 0; n < 5; ++n) {
    d[static_cast<std::size_t>(n)].setZero();
    for (int k = 0; k <= n; ++k)
      d[static_cast<std::size_t>(n)] += kBinomial[n][k] * e[k] * g[static_cast<std::size_t>(n - k)];
  }
}

ReferenceSample StochasticTrajectory::sample(double t) const {
  ReferenceSample r;
  std::array<Vec3, 5> d;
  motion(t, d);
  r.p = start_ + d[0];
  r.v = d[1];
  r.a = d[2];
  r.j = d[3];
  r.s = d[4];
  r.yaw = yaw_;
  return r;
}

StochasticTrajectory StochasticTrajectory::draw(const StochasticSpec& spec, SplitMix64& rng,
                                                const Vec3& start, double duration, double yaw,
                                                double* drawn_speed, double* scale) {
  // Separate statements: the order of the draws fixes every member of a seed.
  const double speed = rng.uniform(spec.speed_lo, spec.speed_hi);
  const double vertical = rng.uniform(spec.vertical_lo, spec.vertical_hi);
  const double log_lo = std::log(spec.band_lo), log_hi = std::log(spec.band_hi);
  std::array<std::vector<Component>, 3> axes;
  for (int axis = 0; axis < 3; ++axis) {
    const int n = rng.uniform_int(spec.components_lo, spec.components_hi);
    std::vector<Component>& comps = axes[static_cast<std::size_t>(axis)];
    std::vector<double> weight;
    double sum_sq = 0;
    for (int k = 0; k < n; ++k) {
      Component c;
      c.omega = 2 * kPi * std::exp(rng.uniform(log_lo, log_hi));
      c.phase = rng.uniform(0, 2 * kPi);
      const double wk = rng.uniform(0.2, 1.0);
      comps.push_back(c);
      weight.push_back(wk);
      sum_sq += wk * wk;
    }
    // rms of a sum of sinusoids of velocity amplitudes V_k is sqrt(sum V_k^2 / 2): each
    // horizontal axis gets speed / sqrt(2), so the horizontal speed has rms `speed`.
    const double rms = axis < 2 ? speed / std::sqrt(2.0) : vertical;
    for (int k = 0; k < n; ++k) {
      const double v_amp = weight[static_cast<std::size_t>(k)] * rms * std::sqrt(2.0 / sum_sq);
      comps[static_cast<std::size_t>(k)].amplitude =
          v_amp / comps[static_cast<std::size_t>(k)].omega;
    }
  }
  StochasticTrajectory traj(start, axes, spec.ramp, duration, yaw);
  // The motion is linear in the amplitudes: one factor brings the peak acceleration of the
  // whole flight (20 Hz grid, ramp included) down to the bound.
  double peak = 0;
  std::array<Vec3, 5> d;
  const long steps = static_cast<long>(std::ceil(duration * 20));
  for (long i = 0; i <= steps; ++i) {
    traj.motion(static_cast<double>(i) / 20, d);
    peak = std::max(peak, d[2].cwiseAbs().maxCoeff());
  }
  double factor = 1;
  if (peak > spec.max_acceleration) {
    factor = spec.max_acceleration / peak;
    for (auto& comps : traj.axes_)
      for (Component& c : comps) c.amplitude *= factor;
  }
  if (drawn_speed) *drawn_speed = speed;
  if (scale) *scale = factor;
  return traj;
}

}  // namespace epc::compiler
