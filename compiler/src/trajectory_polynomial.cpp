#include "epc/compiler/trajectory_polynomial.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace epc::compiler {
namespace {

constexpr int kCoefficients = 8;  // degree 7
constexpr int kChannels = 4;      // x, y, z, yaw

// k! / (k - d)!: the factor d-th differentiation puts on tau^k.
double falling(int k, int d) {
  double f = 1;
  for (int i = 0; i < d; ++i) f *= k - i;
  return f;
}

// d-th derivative with respect to tau of the basis tau^0..tau^7 at tau.
Eigen::Matrix<double, 1, kCoefficients> basis_row(double tau, int d) {
  Eigen::Matrix<double, 1, kCoefficients> row = Eigen::Matrix<double, 1, kCoefficients>::Zero();
  for (int k = d; k < kCoefficients; ++k) row(k) = falling(k, d) * std::pow(tau, k - d);
  return row;
}

std::vector<double> unwrapped_yaw(const std::vector<Waypoint>& waypoints) {
  std::vector<double> yaw(waypoints.size(), 0.0);
  double previous = waypoints.front().yaw.value_or(0.0);
  yaw[0] = previous;
  for (std::size_t i = 1; i < waypoints.size(); ++i) {
    if (waypoints[i].yaw) {
      // The short way round: remainder() maps the change to [-pi, pi].
      previous += std::remainder(*waypoints[i].yaw - previous, 2 * M_PI);
    }
    yaw[i] = previous;
  }
  return yaw;
}

}  // namespace

PolynomialTrajectory::PolynomialTrajectory(const std::vector<Waypoint>& waypoints,
                                           const std::vector<double>& segment_times,
                                           double min_duration) {
  if (waypoints.size() < 2)
    throw std::invalid_argument("PolynomialTrajectory: needs at least 2 waypoints");
  if (segment_times.size() + 1 != waypoints.size())
    throw std::invalid_argument("PolynomialTrajectory: needs one time per segment (" +
                                std::to_string(waypoints.size() - 1) + "), got " +
                                std::to_string(segment_times.size()));
  for (double T : segment_times)
    if (!(T > 0) || !std::isfinite(T))
      throw std::invalid_argument("PolynomialTrajectory: segment times must be positive");
  for (const Waypoint& w : waypoints)
    if (!w.p.allFinite() || (w.yaw && !std::isfinite(*w.yaw)))
      throw std::invalid_argument("PolynomialTrajectory: waypoints must be finite");

  times_ = segment_times;
  yaw_ = unwrapped_yaw(waypoints);
  const int M = segments(), n = kCoefficients * M;
  knots_.assign(M + 1, 0.0);
  for (int i = 0; i < M; ++i) knots_[i + 1] = knots_[i] + times_[i];
  duration_ = std::max(knots_.back(), min_duration);

  // Unknowns: the tau-coefficients of segment i in columns 8 i .. 8 i + 7; one right-hand
  // side per channel. Rows in tau units keep the system scale-free in time: the join rows are
  // the time-derivative condition p_i^(d)(1) / T_i^d = p_{i+1}^(d)(0) / T_{i+1}^d multiplied
  // by T_i^d.
  Mat A = Mat::Zero(n, n), b = Mat::Zero(n, kChannels);
  int row = 0;
  auto target = [&](int w) {
    Eigen::Matrix<double, 1, kChannels> v;
    v << waypoints[w].p.transpose(), yaw_[w];
    return v;
  };
  for (int i = 0; i < M; ++i) {
    A.block(row, kCoefficients * i, 1, kCoefficients) = basis_row(0, 0);
    b.row(row++) = target(i);
    A.block(row, kCoefficients * i, 1, kCoefficients) = basis_row(1, 0);
    b.row(row++) = target(i + 1);
  }
  for (int d = 1; d <= 3; ++d) {  // rest at both ends
    A.block(row++, 0, 1, kCoefficients) = basis_row(0, d);
    A.block(row++, kCoefficients * (M - 1), 1, kCoefficients) = basis_row(1, d);
  }
  for (int i = 0; i + 1 < M; ++i) {
    for (int d = 1; d <= 6; ++d) {
      A.block(row, kCoefficients * i, 1, kCoefficients) = basis_row(1, d);
      A.block(row, kCoefficients * (i + 1), 1, kCoefficients) =
          -std::pow(times_[i] / times_[i + 1], d) * basis_row(0, d);
      ++row;
    }
  }
  const Mat c = A.partialPivLu().solve(b);
  if (!c.allFinite())
    throw std::invalid_argument("PolynomialTrajectory: the segment times give a singular system");
  coefficients_.resize(M);
  for (int i = 0; i < M; ++i) coefficients_[i] = c.block(kCoefficients * i, 0, kCoefficients, 4);
}

PolynomialTrajectory PolynomialTrajectory::rest_to_rest(const Vec3& from, const Vec3& to, double T,
                                                        double yaw_from, double yaw_to) {
  return PolynomialTrajectory({{from, yaw_from}, {to, yaw_to}}, {T});
}

double PolynomialTrajectory::segment_derivative(int segment, int axis, int order, double t) const {
  const double T = times_.at(segment);
  const double tau = (t - knots_[segment]) / T;
  return basis_row(tau, order).dot(coefficients_[segment].col(axis)) / std::pow(T, order);
}

ReferenceSample PolynomialTrajectory::sample(double t) const {
  const double end = knots_.back();
  // Strictly outside [0, end] the trajectory holds; NaN counts as before (still finite).
  const bool before = !(t >= 0), after = t > end;
  const double tc = before ? 0.0 : (after ? end : t);
  // The segment whose interval holds tc (the last one at the very end).
  const int i = static_cast<int>(std::min<std::ptrdiff_t>(
      std::upper_bound(knots_.begin() + 1, knots_.end() - 1, tc) - (knots_.begin() + 1),
      segments() - 1));
  const double T = times_[i], tau = (tc - knots_[i]) / T;
  double values[5][kChannels];
  double scale = 1;
  for (int d = 0; d <= 4; ++d, scale /= T) {
    const Eigen::Matrix<double, 1, kChannels> v = basis_row(tau, d) * coefficients_[i] * scale;
    for (int k = 0; k < kChannels; ++k) values[d][k] = v(k);
  }
  ReferenceSample r;
  r.p << values[0][0], values[0][1], values[0][2];
  r.yaw = values[0][3];
  if (before || after) return r;  // holding: at rest
  r.v << values[1][0], values[1][1], values[1][2];
  r.a << values[2][0], values[2][1], values[2][2];
  r.j << values[3][0], values[3][1], values[3][2];
  r.s << values[4][0], values[4][1], values[4][2];
  r.yaw_rate = values[1][3];
  r.yaw_acc = values[2][3];
  return r;
}

PeakRates PolynomialTrajectory::peaks(int per_segment) const {
  PeakRates peak;
  for (int i = 0; i < segments(); ++i) {
    for (int k = 0; k <= per_segment; ++k) {
      const double t = knots_[i] + times_[i] * k / per_segment;
      Vec3 v, a;
      for (int axis = 0; axis < 3; ++axis) {
        v(axis) = segment_derivative(i, axis, 1, t);
        a(axis) = segment_derivative(i, axis, 2, t);
      }
      peak.speed = std::max(peak.speed, v.norm());
      peak.acceleration = std::max(peak.acceleration, a.norm());
    }
  }
  return peak;
}

PolynomialTrajectory report_rest_to_rest(ReportExample example) {
  const bool sim = example == ReportExample::kFourMetersIn1_5s;
  const Vec3 from(0, 0, 1);
  return PolynomialTrajectory::rest_to_rest(from, from + Vec3(0, sim ? 4.0 : 2.5, 0),
                                            sim ? 1.5 : 1.3);
}

PolynomialTrajectory fit_within_limits(const std::vector<Waypoint>& waypoints, double max_speed,
                                       double max_acceleration, double min_duration) {
  if (!(max_speed > 0) || !(max_acceleration > 0))
    throw std::invalid_argument("fit_within_limits: bounds must be positive");
  if (waypoints.size() < 2) throw std::invalid_argument("fit_within_limits: needs 2 waypoints");
  const std::vector<double> yaw = unwrapped_yaw(waypoints);
  std::vector<double> times(waypoints.size() - 1);
  for (std::size_t i = 0; i + 1 < waypoints.size(); ++i) {
    const double d = (waypoints[i + 1].p - waypoints[i].p).norm();
    // Any positive floor works (the scaling below fixes the level); it keeps a repeated
    // waypoint from making a zero-length segment.
    times[i] = std::max(
        {d / max_speed, std::sqrt(d / max_acceleration), std::abs(yaw[i + 1] - yaw[i]), 0.1});
  }
  // Uniform scaling of the times keeps the tau-coefficients (the system is scale-free), so
  // speed scales by 1/k and acceleration by 1/k^2; the margin absorbs rounding.
  // The margin covers what a grid of 400 points per segment can miss of a smooth peak
  // (relative error about |f''| / f (dtau / 2)^2 / 2 < 1e-5 for these profiles).
  constexpr double kMargin = 1.0 + 1e-4;
  for (int grid = 400, round = 0; round < 8; ++round, grid *= 4) {
    const PeakRates pk = PolynomialTrajectory(waypoints, times).peaks(grid);
    const double k = std::max(pk.speed / max_speed, std::sqrt(pk.acceleration / max_acceleration));
    if (round > 0 && k <= 1.0) break;
    if (!(k > 0)) break;  // every waypoint the same: nothing moves
    for (double& T : times) T *= k * kMargin;
  }
  return PolynomialTrajectory(waypoints, times, min_duration);
}

}  // namespace epc::compiler
