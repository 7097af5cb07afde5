#include "epc/robust/chi_square.hpp"

#include <math.h>  // lgamma_r

#include <cmath>
#include <limits>
#include <stdexcept>

namespace epc {
namespace {

constexpr double kGammaEps = std::numeric_limits<double>::epsilon();
constexpr double kLentzTiny = std::numeric_limits<double>::min() / kGammaEps;
constexpr int kMaxTerms = 100000;

// log Gamma(a) for a > 0. glibc's lgamma writes the global signgam, a data race when two
// threads build tightenings at once; its reentrant lgamma_r does not.
double log_gamma(double a) {
#if defined(__GLIBC__)
  int sign = 0;
  return lgamma_r(a, &sign);
#else
  return std::lgamma(a);
#endif
}

// e^{-x} x^a / Gamma(a), the factor shared by the series and the continued fraction. Formed in
// logarithms so that neither power nor exponential overflows on its own.
double gamma_prefactor(double a, double x) {
  return std::exp(a * std::log(x) - x - log_gamma(a));
}

// P(a, x) by its power series, used for x < a + 1 where it converges fastest:
// P = e^{-x} x^a / Gamma(a) * sum_n x^n / (a (a+1) ... (a+n)).
double gamma_p_series(double a, double x) {
  double term = 1.0 / a;
  double sum = term;
  for (int n = 1; n < kMaxTerms; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * kGammaEps) break;
  }
  return sum * gamma_prefactor(a, x);
}

// Q(a, x) by its continued fraction (modified Lentz), used for x >= a + 1:
// Q = e^{-x} x^a / Gamma(a) * 1 / (x + 1 - a - 1 (1 - a) / (x + 3 - a - 2 (2 - a) / ...)).
double gamma_q_fraction(double a, double x) {
  double b = x + 1.0 - a;
  double c = 1.0 / kLentzTiny;
  double d = 1.0 / b;
  double h = d;
  for (int i = 1; i < kMaxTerms; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kLentzTiny) d = kLentzTiny;
    c = b + an / c;
    if (std::abs(c) < kLentzTiny) c = kLentzTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1.0) < kGammaEps) break;
  }
  return h * gamma_prefactor(a, x);
}

bool bad_gamma_arguments(double a, double x) {
  return !(a > 0.0) || !std::isfinite(a) || !(x >= 0.0);
}

}  // namespace

double regularized_gamma_p(double a, double x) {
  if (bad_gamma_arguments(a, x)) return std::numeric_limits<double>::quiet_NaN();
  if (x == 0.0) return 0.0;
  if (std::isinf(x)) return 1.0;
  return x < a + 1.0 ? gamma_p_series(a, x) : 1.0 - gamma_q_fraction(a, x);
}

double regularized_gamma_q(double a, double x) {
  if (bad_gamma_arguments(a, x)) return std::numeric_limits<double>::quiet_NaN();
  if (x == 0.0) return 1.0;
  if (std::isinf(x)) return 0.0;
  return x < a + 1.0 ? 1.0 - gamma_p_series(a, x) : gamma_q_fraction(a, x);
}

double chi_square_cdf(int dof, double x) {
  if (dof < 1) return std::numeric_limits<double>::quiet_NaN();
  if (!(x > 0.0)) return std::isnan(x) ? x : 0.0;
  return regularized_gamma_p(0.5 * dof, 0.5 * x);
}

double chi_square_survival(int dof, double x) {
  if (dof < 1) return std::numeric_limits<double>::quiet_NaN();
  if (!(x > 0.0)) return std::isnan(x) ? x : 1.0;
  return regularized_gamma_q(0.5 * dof, 0.5 * x);
}

namespace {

// The quantile in the gamma variable y = x / 2 with shape a = dof / 2. The residual r(y) is
// increasing in y and vanishes at the root: P(a, y) - p in the lower half, (1 - p) - Q(a, y)
// in the upper half, where 1 - p is exact (Sterbenz) and Q keeps the tail's digits.
struct GammaRoot {
  double a;
  double p;
  bool upper;
  double target;

  double residual(double y) const {
    return upper ? target - regularized_gamma_q(a, y) : regularized_gamma_p(a, y) - target;
  }
  // dP/dy = y^{a-1} e^{-y} / Gamma(a), the slope of either residual.
  double slope(double y) const { return std::exp((a - 1.0) * std::log(y) - y - log_gamma(a)); }
};

double solve_gamma_root(const GammaRoot& g) {
  // Bracket [lo, hi] with r(lo) < 0 <= r(hi); r(0) = -p < 0.
  double lo = 0.0;
  double hi = g.a > 1.0 ? g.a : 1.0;
  for (int i = 0; i < 2000 && g.residual(hi) < 0.0; ++i) {
    lo = hi;
    hi *= 2.0;
  }
  double y = 0.5 * (lo + hi);
  for (int it = 0; it < 1000; ++it) {
    const double r = g.residual(y);
    if (r == 0.0) return y;
    if (r < 0.0)
      lo = y;
    else
      hi = y;
    // Newton step; a step that leaves the bracket (or a flat or non-finite slope) bisects.
    double next = y - r / g.slope(y);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const bool converged =
        std::abs(next - y) <= 2.0 * kGammaEps * next || hi - lo <= 2.0 * kGammaEps * hi;
    y = next;
    if (converged) break;
  }
  return y;
}

}  // namespace

double chi_square_quantile(int dof, double probability) {
  if (dof < 1) throw std::invalid_argument("chi_square_quantile: dof must be at least 1");
  if (!(probability > 0.0 && probability < 1.0))
    throw std::invalid_argument("chi_square_quantile: probability must lie in (0, 1)");
  GammaRoot g{0.5 * dof, probability, probability > 0.5, 0.0};
  g.target = g.upper ? 1.0 - probability : probability;
  return 2.0 * solve_gamma_root(g);
}

}  // namespace epc
