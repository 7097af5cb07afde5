#include "epc/flight/trajectory_manager.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace epc::flight {
namespace {

constexpr int kC = TrajectoryManager::kDegree + 1;  // coefficients per channel
constexpr double kPi = 3.14159265358979323846;
const double kInf = std::numeric_limits<double>::infinity();

// Derivative `order` of sum_k c[k] tau^k (degree kC - 1), Horner on the derivative's
// coefficients k!/(k-order)! c[k].
double eval(const double* c, int order, double tau) {
  double v = 0.0;
  for (int k = kC - 1; k >= order; --k) {
    double f = 1.0;
    for (int i = 0; i < order; ++i) f *= static_cast<double>(k - i);
    v = v * tau + f * c[k];
  }
  return v;
}

// Real roots in (0, T) of a0 + a1 x + a2 x^2 (degree <= 2); returns how many were written.
int quadratic_roots(double a0, double a1, double a2, double T, double* out) {
  int n = 0;
  auto keep = [&](double x) {
    if (x > 0.0 && x < T) out[n++] = x;
  };
  if (std::abs(a2) < 1e-300) {
    if (std::abs(a1) > 1e-300) keep(-a0 / a1);
    return n;
  }
  const double disc = a1 * a1 - 4 * a2 * a0;
  if (disc < 0) return n;
  // The numerically stable pair (no cancellation between -a1 and the root).
  const double q = -0.5 * (a1 + std::copysign(std::sqrt(disc), a1));
  if (q != 0.0) {
    keep(q / a2);
    keep(a0 / q);
  } else {
    keep(0.0);
  }
  return n;
}

// Roots in (0, T) of the cubic a0 + a1 x + a2 x^2 + a3 x^3: the cubic is monotone between the
// roots of its derivative, so each sign change there is bracketed and bisected to rounding.
int cubic_roots(const double a[4], double T, double* out) {
  if (std::abs(a[3]) < 1e-300) return quadratic_roots(a[0], a[1], a[2], T, out);
  double cuts[4];
  int nc = 0;
  cuts[nc++] = 0.0;
  double crit[2];
  const int ncrit = quadratic_roots(a[1], 2 * a[2], 3 * a[3], T, crit);
  if (ncrit == 2 && crit[1] < crit[0]) std::swap(crit[0], crit[1]);
  for (int i = 0; i < ncrit; ++i) cuts[nc++] = crit[i];
  cuts[nc++] = T;
  auto f = [&](double x) { return ((a[3] * x + a[2]) * x + a[1]) * x + a[0]; };
  int n = 0;
  for (int i = 0; i + 1 < nc; ++i) {
    double lo = cuts[i], hi = cuts[i + 1];
    double flo = f(lo), fhi = f(hi);
    if (flo == 0.0) {
      if (lo > 0.0) out[n++] = lo;
      continue;
    }
    if ((flo < 0) == (fhi < 0)) continue;
    for (int it = 0; it < 200 && hi - lo > 1e-15 * std::max(1.0, hi); ++it) {
      const double mid = 0.5 * (lo + hi), fm = f(mid);
      if ((fm < 0) == (flo < 0)) {
        lo = mid;
        flo = fm;
      } else {
        hi = mid;
      }
    }
    out[n++] = 0.5 * (lo + hi);
  }
  return n;
}

// max over [0, T] of |derivative `order`| of a quintic channel (order 1: a quartic, whose
// extrema are at the ends or at the cubic's roots; order 2: a cubic, the quadratic's roots).
double max_abs_derivative(const double* c, int order, double T) {
  double pts[6];
  int n = 0;
  if (order == 1) {
    // a(tau) = 2 c2 + 6 c3 tau + 12 c4 tau^2 + 20 c5 tau^3
    const double a[4] = {2 * c[2], 6 * c[3], 12 * c[4], 20 * c[5]};
    n = cubic_roots(a, T, pts);
  } else {
    n = quadratic_roots(6 * c[3], 24 * c[4], 60 * c[5], T, pts);
  }
  double m = std::max(std::abs(eval(c, order, 0.0)), std::abs(eval(c, order, T)));
  for (int i = 0; i < n; ++i) m = std::max(m, std::abs(eval(c, order, pts[i])));
  return m;
}

// The quintic on [0, T] with value, slope and curvature x0 at 0 and x1 at T.
void quintic(const double x0[3], const double x1[3], double T, double* c) {
  for (int k = 0; k < kC; ++k) c[k] = 0.0;
  c[0] = x0[0];
  c[1] = x0[1];
  c[2] = 0.5 * x0[2];
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  // The residuals at T after the first three terms, solved for c3, c4, c5 (closed form of the
  // 3 x 3 system [T^3 T^4 T^5; 3T^2 4T^3 5T^4; 6T 12T^2 20T^3]).
  const double h0 = x1[0] - (c[0] + c[1] * T + c[2] * T2);
  const double h1 = x1[1] - (c[1] + 2 * c[2] * T);
  const double h2 = x1[2] - 2 * c[2];
  c[3] = (20 * h0 - 8 * h1 * T + h2 * T2) / (2 * T3);
  c[4] = (-30 * h0 + 14 * h1 * T - 2 * h2 * T2) / (2 * T4);
  c[5] = (12 * h0 - 6 * h1 * T + h2 * T2) / (2 * T5);
}

bool finite3(const Vec3& v) {
  return std::isfinite(v(0)) && std::isfinite(v(1)) && std::isfinite(v(2));
}

}  // namespace

const char* to_string(QueueStatus s) {
  switch (s) {
    case QueueStatus::kAccepted:
      return "accepted";
    case QueueStatus::kFull:
      return "the reference queue is full";
    case QueueStatus::kInvalid:
      return "invalid reference (non-finite value or negative duration)";
    case QueueStatus::kUnreachable:
      return "no connector within the limits and the longest duration reaches it";
  }
  return "unknown";
}

TrajectoryManager::TrajectoryManager(int capacity, const ConnectorLimits& limits)
    : ring_(static_cast<std::size_t>(std::max(2, capacity))), limits_(limits) {
  reset(0.0, Vec3::Zero(), 0.0);
}

void TrajectoryManager::reset(double t, const Vec3& p, double yaw) {
  head_ = 0;
  count_ = 0;
  Segment s;
  s.kind = SegmentKind::kHold;
  s.t0 = std::isfinite(t) ? t : 0.0;
  s.duration = kInf;
  for (int i = 0; i < 3; ++i) s.c[i][0] = std::isfinite(p(i)) ? p(i) : 0.0;
  s.c[3][0] = std::isfinite(yaw) ? yaw : 0.0;
  append(s);
}

void TrajectoryManager::append(const Segment& s) {
  ring_[static_cast<std::size_t>((head_ + count_) % static_cast<int>(ring_.size()))] = s;
  ++count_;
}

double TrajectoryManager::close_end(double now) {
  Segment& last = back();
  if (last.duration == kInf) {
    last.duration = std::max(0.0, now - last.t0);
    return last.t0 + last.duration;
  }
  return std::max(now, last.t0 + last.duration);
}

void TrajectoryManager::end_state(double out[4][3]) const {
  const Segment& last = at(count_ - 1);
  const double tau = last.duration == kInf ? 0.0 : last.duration;
  for (int ch = 0; ch < 4; ++ch)
    for (int d = 0; d < 3; ++d) out[ch][d] = eval(last.c[ch], d, tau);
}

bool TrajectoryManager::connector(const double from[4][3], const double to[4][3], double t0,
                                  Segment& out) const {
  const double bound[3] = {limits_.max_speed, limits_.max_acceleration, limits_.max_yaw_rate};
  for (double T = limits_.min_duration; T <= limits_.max_duration * (1 + 1e-12); T *= 1.05) {
    Segment s;
    s.kind = SegmentKind::kConnector;
    s.t0 = t0;
    s.duration = T;
    bool ok = true;
    for (int ch = 0; ch < 4 && ok; ++ch) {
      quintic(from[ch], to[ch], T, s.c[ch]);
      // Within the limit, or within what the boundary states already ask for.
      const int orders = ch < 3 ? 2 : 1;
      for (int d = 1; d <= orders && ok; ++d) {
        const double lim = std::max(ch < 3 ? bound[d - 1] : bound[2],
                                    std::max(std::abs(from[ch][d]), std::abs(to[ch][d])));
        ok = max_abs_derivative(s.c[ch], d, T) <= lim * (1 + 1e-9);
      }
    }
    if (ok) {
      out = s;
      return true;
    }
  }
  return false;
}

QueueStatus TrajectoryManager::push_hold(double now, const Vec3& p, double yaw, double duration) {
  if (!std::isfinite(now) || !finite3(p) || !std::isfinite(yaw) || std::isnan(duration) ||
      duration < 0)
    return QueueStatus::kInvalid;
  if (capacity() - count_ < 2) return QueueStatus::kFull;
  if (!(limits_.max_speed > 0 && limits_.max_acceleration > 0 && limits_.max_yaw_rate > 0 &&
        limits_.min_duration > 0))
    return QueueStatus::kInvalid;
  // Plan on copies: the queue changes only once everything fits.
  const Segment saved = at(count_ - 1);
  const double t0 = close_end(now);
  double from[4][3], to[4][3] = {};
  end_state(from);
  if (t0 > saved.t0 + (saved.duration == kInf ? 0.0 : saved.duration))
    for (int ch = 0; ch < 4; ++ch) from[ch][1] = from[ch][2] = 0.0;  // resting after the end
  for (int i = 0; i < 3; ++i) to[i][0] = p(i);
  to[3][0] = from[3][0] + std::remainder(yaw - from[3][0], 2 * kPi);  // the nearest turn
  Segment c;
  if (!connector(from, to, t0, c)) {
    back() = saved;
    return QueueStatus::kUnreachable;
  }
  append(c);
  Segment h;
  h.kind = SegmentKind::kHold;
  h.t0 = c.t0 + c.duration;
  h.duration = duration > 0 ? duration : kInf;
  for (int ch = 0; ch < 4; ++ch) h.c[ch][0] = to[ch][0];
  append(h);
  return QueueStatus::kAccepted;
}

QueueStatus TrajectoryManager::push_polynomial(double now, const PolynomialPiece& piece) {
  if (!std::isfinite(now) || !(piece.duration > 0) || !std::isfinite(piece.duration))
    return QueueStatus::kInvalid;
  for (int ch = 0; ch < 4; ++ch)
    for (int k = 0; k < kC; ++k)
      if (!std::isfinite(piece.coefficients[ch][k])) return QueueStatus::kInvalid;
  if (capacity() - count_ < 2) return QueueStatus::kFull;
  const Segment saved = at(count_ - 1);
  const double t0 = close_end(now);
  double from[4][3], to[4][3];
  end_state(from);
  if (t0 > saved.t0 + (saved.duration == kInf ? 0.0 : saved.duration))
    for (int ch = 0; ch < 4; ++ch) from[ch][1] = from[ch][2] = 0.0;
  bool joined = true;
  for (int ch = 0; ch < 4; ++ch)
    for (int d = 0; d < 3; ++d) {
      to[ch][d] = eval(piece.coefficients[ch], d, 0.0);
      joined =
          joined && std::abs(to[ch][d] - from[ch][d]) <= 1e-12 * std::max(1.0, std::abs(to[ch][d]));
    }
  double start = t0;
  if (!joined) {
    Segment c;
    if (!connector(from, to, t0, c)) {
      back() = saved;
      return QueueStatus::kUnreachable;
    }
    append(c);
    start = c.t0 + c.duration;
  }
  Segment s;
  s.kind = SegmentKind::kPolynomial;
  s.t0 = start;
  s.duration = piece.duration;
  for (int ch = 0; ch < 4; ++ch)
    for (int k = 0; k < kC; ++k) s.c[ch][k] = piece.coefficients[ch][k];
  append(s);
  return QueueStatus::kAccepted;
}

QueueStatus TrajectoryManager::push_waypoints(double now, const Waypoint* points, int count) {
  if (count < 0 || (count > 0 && points == nullptr)) return QueueStatus::kInvalid;
  for (int i = 0; i < count; ++i)
    if (!std::isfinite(points[i].dwell) || points[i].dwell < 0) return QueueStatus::kInvalid;
  if (capacity() - count_ < 2 * count) return QueueStatus::kFull;
  // Each waypoint closes the open hold the one before left, so only the queue's last segment
  // before the list and its length need restoring if one fails.
  const Segment saved = at(count_ - 1);
  const int size = count_;
  for (int i = 0; i < count; ++i) {
    const Waypoint& w = points[i];
    // A dwell of 0 leaves the hold open: the next waypoint's push closes it at its start.
    const QueueStatus s = push_hold(now, w.p, w.yaw, w.dwell);
    if (s != QueueStatus::kAccepted) {
      count_ = size;
      back() = saved;
      return s;
    }
  }
  return QueueStatus::kAccepted;
}

QueueStatus TrajectoryManager::push_step(double now, const Vec3& p, double yaw, double duration) {
  if (!std::isfinite(now) || !finite3(p) || !std::isfinite(yaw) || std::isnan(duration) ||
      duration < 0)
    return QueueStatus::kInvalid;
  if (capacity() - count_ < 1) return QueueStatus::kFull;
  Segment h;
  h.kind = SegmentKind::kStep;
  h.t0 = close_end(now);
  h.duration = duration > 0 ? duration : kInf;
  for (int i = 0; i < 3; ++i) h.c[i][0] = p(i);
  h.c[3][0] = yaw;
  append(h);
  return QueueStatus::kAccepted;
}

void TrajectoryManager::truncate(double now) {
  if (!std::isfinite(now)) return;
  while (count_ > 1 && back().t0 > now) --count_;
  Segment& last = back();
  const double cut = std::max(0.0, now - last.t0);
  if (cut < last.duration) last.duration = cut;  // an open hold too (duration +inf)
}

void TrajectoryManager::advance(double now) {
  while (count_ > 1 && at(0).t0 + at(0).duration < now) {
    head_ = (head_ + 1) % static_cast<int>(ring_.size());
    --count_;
  }
}

void TrajectoryManager::sample(double t, StateReference& out) const {
  // The last live segment starting at or before t (binary search over start times).
  int lo = 0, hi = count_ - 1;
  while (lo < hi) {
    const int mid = (lo + hi + 1) / 2;
    if (at(mid).t0 <= t)
      lo = mid;
    else
      hi = mid - 1;
  }
  const Segment& s = at(lo);
  double tau = std::isfinite(t) ? std::max(0.0, t - s.t0) : 0.0;
  const bool after = s.duration != kInf && tau > s.duration;  // past the queue's end: at rest
  if (after) tau = s.duration;
  const int top = after ? 0 : 4;
  double d[4][5] = {};
  for (int ch = 0; ch < 4; ++ch)
    for (int k = 0; k <= (ch < 3 ? top : std::min(top, 2)); ++k) d[ch][k] = eval(s.c[ch], k, tau);
  out.p = Vec3(d[0][0], d[1][0], d[2][0]);
  out.v = Vec3(d[0][1], d[1][1], d[2][1]);
  out.flat.a = Vec3(d[0][2], d[1][2], d[2][2]);
  out.flat.j = Vec3(d[0][3], d[1][3], d[2][3]);
  out.flat.s = Vec3(d[0][4], d[1][4], d[2][4]);
  out.flat.yaw = d[3][0];
  out.flat.yaw_rate = d[3][1];
  out.flat.yaw_acc = d[3][2];
}

}  // namespace epc::flight
