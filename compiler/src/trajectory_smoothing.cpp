#include "trajectory_smoothing.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace epc::compiler {
namespace {

constexpr int kP = SmoothingSpline::kDegree;

}  // namespace

int SmoothingSpline::interval(double x) const {
  // Index m with knot(m) <= x < knot(m + 1) inside the domain; the last interval is closed.
  const double u = std::floor((x - t0_) / h_);
  const int k = static_cast<int>(std::clamp(u, 0.0, static_cast<double>(segments_ - 1)));
  return kP + k;
}

SmoothingSpline::SmoothingSpline(const std::vector<double>& t, const Mat& y, double cutoff_hz) {
  const int n = static_cast<int>(t.size());
  if (n < 4 || y.rows() != n) throw std::invalid_argument("SmoothingSpline: needs 4 rows");
  if (!(cutoff_hz > 0)) throw std::invalid_argument("SmoothingSpline: cutoff must be positive");
  t0_ = t.front();
  t1_ = t.back();
  const double span = t1_ - t0_;
  segments_ = std::max(1, static_cast<int>(std::ceil(span * 8 * cutoff_hz)));
  h_ = span / segments_;
  for (int j = 1; j <= kP; ++j) inv_span_[j] = 1.0 / (j * h_);
  const int nb = segments_ + kP;

  // Normal equations (B'B + lambda D4'D4) c = B'y. The matrix is symmetric with bandwidth
  // kP: band[i * (kP + 1) + d] holds N(i, i + d), so memory grows with the knots, not with
  // (kP + 1)^2 entries per row of data.
  std::vector<double> band(static_cast<std::size_t>(nb) * (kP + 1), 0.0);
  auto add = [&](int i, int j, double v) {
    if (j >= i) band[static_cast<std::size_t>(i) * (kP + 1) + static_cast<std::size_t>(j - i)] += v;
  };
  Mat rhs = Mat::Zero(nb, y.cols());
  double basis[kP + 1], left[kP + 1], right[kP + 1];
  for (int i = 0; i < n; ++i) {
    const double x = t[i];
    const int m = interval(x);
    // Cox-de Boor: the kP + 1 non-zero basis functions at x (The NURBS Book, A2.2).
    basis[0] = 1;
    for (int j = 1; j <= kP; ++j) {
      left[j] = x - knot(m + 1 - j);
      right[j] = knot(m + j) - x;
      double saved = 0;
      for (int r = 0; r < j; ++r) {
        const double temp = basis[r] / (right[r + 1] + left[j - r]);
        basis[r] = saved + right[r + 1] * temp;
        saved = left[j - r] * temp;
      }
      basis[j] = saved;
    }
    const int first = m - kP;
    for (int a = 0; a <= kP; ++a) {
      rhs.row(first + a) += basis[a] * y.row(i);
      for (int b = a; b <= kP; ++b) add(first + a, first + b, basis[a] * basis[b]);
    }
  }
  // Penalty weight per data point (see the header): scaled by the data points per knot
  // interval so that the cutoff does not move with the sample rate.
  const double dt = span / (n - 1);
  const double lambda = (h_ / dt) * std::pow(2 * std::sin(M_PI * cutoff_hz * h_), -8);
  const double d4[5] = {1, -4, 6, -4, 1};
  for (int r = 0; r + 4 < nb; ++r)
    for (int a = 0; a < 5; ++a)
      for (int b = a; b < 5; ++b) add(r + a, r + b, lambda * d4[a] * d4[b]);
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(band.size() * 2);
  for (int i = 0; i < nb; ++i)
    for (int d = 0; d <= kP && i + d < nb; ++d) {
      const double v = band[static_cast<std::size_t>(i) * (kP + 1) + static_cast<std::size_t>(d)];
      entries.emplace_back(i, i + d, v);
      if (d > 0) entries.emplace_back(i + d, i, v);
    }
  Eigen::SparseMatrix<double> N(nb, nb);
  N.setFromTriplets(entries.begin(), entries.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(N);
  if (ldlt.info() != Eigen::Success)
    throw std::invalid_argument("SmoothingSpline: singular normal equations");
  coefficients_.resize(kMaxOrder + 1);
  coefficients_[0] = ldlt.solve(rhs);
  // Derivative of a uniform B-spline: differences of the coefficients over h, one degree
  // lower, same knot vector.
  for (int d = 1; d <= kMaxOrder; ++d) {
    const Mat& prev = coefficients_[d - 1];
    Mat next = Mat::Zero(nb, y.cols());
    for (int i = d; i < nb; ++i) next.row(i) = (prev.row(i) - prev.row(i - 1)) / h_;
    coefficients_[d] = std::move(next);
  }
}

void SmoothingSpline::evaluate(double t, int order, Vec& out) const {
  out.resize(channels());
  evaluate_orders(t, order, order, out.data());
}

void SmoothingSpline::evaluate_orders(double t, int first, int last, double* out) const {
  Basis b;
  basis(t, b);
  evaluate_orders(b, first, last, out);
}

void SmoothingSpline::basis(double t, Basis& out) const {
  const double x = std::clamp(t, t0_, t1_);
  const int m = interval(x);
  out.m = m;
  // Cox-de Boor (The NURBS Book, A2.2), keeping every level. On uniform knots the
  // denominator of level j is j h.
  double(*N)[kP + 1] = out.N;
  double left[kP + 1], right[kP + 1];
  N[0][0] = 1;
  for (int j = 1; j <= kP; ++j) {
    left[j] = x - knot(m + 1 - j);
    right[j] = knot(m + j) - x;
    double saved = 0;
    for (int r = 0; r < j; ++r) {
      const double temp = N[j - 1][r] * inv_span_[j];
      N[j][r] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    N[j][j] = saved;
  }
}

void SmoothingSpline::evaluate_orders(const Basis& b, int first, int last, double* out) const {
  const int m = b.m, nc = channels();
  // Derivative d is the degree-(kP - d) spline of coefficients_[d] (rows m - q .. m act on
  // interval m): a dot product with that level of the triangle.
  for (int d = first; d <= last; ++d) {
    const int q = kP - d;
    const Mat& c = coefficients_[static_cast<std::size_t>(d)];
    const double* basis = b.N[q];
    for (int ch = 0; ch < nc; ++ch) {
      const double* col = c.data() + c.rows() * ch + (m - q);
      double v = 0;
      for (int i = 0; i <= q; ++i) v += basis[i] * col[i];
      out[(d - first) * nc + ch] = v;
    }
  }
}

}  // namespace epc::compiler
