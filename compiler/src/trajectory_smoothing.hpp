#pragma once
// Penalized smoothing spline (P-spline) used to differentiate sampled references.
//
// The fit is a spline of degree 7 on uniform knots, spacing h, with coefficients c that
// minimize  sum_i |y_i - f(t_i)|^2 + lambda |D4 c|^2,  D4 the fourth-difference matrix
// (Eilers & Marx). The fourth difference of the coefficients is h^4 times the spline's
// snap, so the penalty is a discrete integral of squared snap: the fit is a minimum-snap
// smoother, like the waypoint polynomials. The normal equations are banded (bandwidth 7)
// and are solved with a sparse LDL' factorization, O(rows) work and memory.
//
// The smoothing acts as a zero-phase low-pass filter. On uniform data the penalty's
// frequency response is 1 / (1 + lambda' (2 sin(w h / 2))^8), lambda' = lambda dt / h the
// penalty per data point, so lambda' = (2 sin(pi f_c h))^-8 puts the half-power point near
// f_c. h = 1 / (8 f_c) keeps that operating point well conditioned (lambda' about 8.5) while
// the degree-7 basis still represents every frequency up to several times f_c. Degree 7
// leaves the snap (4th derivative) a C2 cubic spline: smooth, and exact derivatives of the
// same function, so velocity is exactly d/dt of position and so on.
#include <vector>

#include "epc/types.hpp"

namespace epc::compiler {

class SmoothingSpline {
 public:
  static constexpr int kDegree = 7;
  static constexpr int kMaxOrder = 4;  ///< highest derivative evaluate() serves

  /// Fits each column of y (rows = t.size(), t strictly increasing, at least 4 rows) with
  /// half-power frequency cutoff_hz (> 0). Allocates O(rows * channels).
  SmoothingSpline(const std::vector<double>& t, const Mat& y, double cutoff_hz);

  /// Derivative `order` (0..kMaxOrder) of every channel at t, clamped to [t.front(),
  /// t.back()]. No allocation when `out` has the right size.
  void evaluate(double t, int order, Vec& out) const;
  /// Derivatives first..last (0 <= first <= last <= kMaxOrder) of every channel at t, clamped
  /// as evaluate(): out[(d - first) * channels() + ch]. One pass of the basis recursion serves
  /// every order (the degree-(7 - d) basis that derivative d needs is a level of the degree-7
  /// triangle), so a reference sample costs one recursion and a dot product per order and
  /// channel. Allocates nothing; evaluate() gives the same numbers.
  void evaluate_orders(double t, int first, int last, double* out) const;

  /// The basis at one time: the interval and every level of the recursion. Splines fitted to
  /// the same times with the same cutoff share their knots (same_knots), so one basis serves
  /// them all.
  struct Basis {
    int m = 0;
    double N[kDegree + 1][kDegree + 1];  ///< N[q][i] = N_{m-q+i,q}(t)
  };
  void basis(double t, Basis& out) const;
  /// evaluate_orders() on a basis computed by a spline with the same knots.
  void evaluate_orders(const Basis& b, int first, int last, double* out) const;
  bool same_knots(const SmoothingSpline& o) const {
    return t0_ == o.t0_ && t1_ == o.t1_ && h_ == o.h_ && segments_ == o.segments_;
  }
  int channels() const { return static_cast<int>(coefficients_[0].cols()); }
  double knot_spacing() const { return h_; }
  /// Knot j of the uniform sequence (knot(kDegree) is the first sample's time).
  double knot(int j) const { return t0_ + (j - kDegree) * h_; }
  /// Index m with knot(m) <= x < knot(m + 1), x clamped into the domain.
  int interval(double x) const;
  /// B-spline coefficients of derivative `order`, one column per channel (rows m - (7 - order)
  /// .. m act on interval m).
  const Mat& coefficients(int order) const {
    return coefficients_[static_cast<std::size_t>(order)];
  }

 private:
  double t0_ = 0, t1_ = 0, h_ = 1;
  double inv_span_[kDegree + 1] = {};  ///< 1 / (j h): every knot span of j intervals
  int segments_ = 1;
  /// coefficients_[d]: B-spline coefficients of the d-th derivative (degree 7 - d), rows
  /// d .. basis-1 used (the derivative of a B-spline drops the first coefficient).
  std::vector<Mat> coefficients_;
};

}  // namespace epc::compiler
