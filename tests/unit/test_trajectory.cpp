// Reference generators: derivatives against finite differences, the polynomial's boundary,
// continuity and optimality conditions, the speed and acceleration bounds, and families
// that are reproducible member by member.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>

#include "epc/compiler/trajectory.hpp"
#include "epc/compiler/trajectory_family.hpp"
#include "epc/compiler/trajectory_polynomial.hpp"

namespace epc::compiler {
namespace {

// Central differences of each derivative against the next one. The step balances the
// truncation error (e^2 / 6 times the derivative two orders up: below 1e-10 * |p^(6)|)
// with rounding (1e-16 |value| / e = 1e-11 |value|); tolerances are relative to the size
// of the derivative checked.
void expect_consistent_derivatives(const Trajectory& tr, double t, const std::string& what) {
  const double e = 1e-5;
  const ReferenceSample m = tr.sample(t - e), p = tr.sample(t + e), c = tr.sample(t);
  auto check = [&](const Vec3& lo, const Vec3& hi, const Vec3& d, const Vec3& value,
                   const char* name) {
    const double tol = 1e-6 * (1 + d.norm() + value.norm());
    EXPECT_LT(((hi - lo) / (2 * e) - d).norm(), tol) << what << " " << name << " t=" << t;
  };
  check(m.p, p.p, c.v, c.p, "v");
  check(m.v, p.v, c.a, c.v, "a");
  check(m.a, p.a, c.j, c.a, "j");
  check(m.j, p.j, c.s, c.j, "s");
  const double tol_yaw = 1e-6 * (1 + std::abs(c.yaw_rate) + std::abs(c.yaw_acc));
  EXPECT_NEAR((p.yaw - m.yaw) / (2 * e), c.yaw_rate, tol_yaw) << what << " yaw_rate t=" << t;
  EXPECT_NEAR((p.yaw_rate - m.yaw_rate) / (2 * e), c.yaw_acc, tol_yaw)
      << what << " yaw_acc t=" << t;
}

void expect_finite(const ReferenceSample& r, const std::string& what) {
  EXPECT_TRUE(r.p.allFinite() && r.v.allFinite() && r.a.allFinite() && r.j.allFinite() &&
              r.s.allFinite() && std::isfinite(r.yaw) && std::isfinite(r.yaw_rate) &&
              std::isfinite(r.yaw_acc))
      << what;
}

TrajectoryFamilySpec spec_of(TrajectoryKind kind, int count, std::uint64_t seed) {
  TrajectoryFamilySpec s;
  s.kind = kind;
  s.count = count;
  s.seed = seed;
  return s;
}

std::vector<TrajectoryFamily> random_families() {
  std::vector<TrajectoryFamily> out;
  TrajectoryFamilySpec circle = spec_of(TrajectoryKind::kCircle, 12, 11);
  circle.radius = {0.5, 3.0};
  circle.speed = {0.5, 2.5};
  circle.height = {0.5, 2};
  circle.center_x = {-1, 1};
  circle.yaw_mode = YawMode::kVelocity;
  out.emplace_back(circle);
  circle.yaw_mode = YawMode::kConstant;
  circle.yaw = {-3, 3};
  circle.seed = 21;
  out.emplace_back(circle);
  TrajectoryFamilySpec lem = spec_of(TrajectoryKind::kLemniscate, 12, 5);
  lem.size = {0.5, 3};
  lem.period = {4, 15};
  lem.yaw_mode = YawMode::kVelocity;
  out.emplace_back(lem);
  TrajectoryFamilySpec line = spec_of(TrajectoryKind::kLine, 12, 3);
  line.length = {0.5, 4};
  line.direction = {-3, 3};
  line.climb = {-1, 1};
  line.segment_time = {1, 3};
  out.emplace_back(line);
  TrajectoryFamilySpec rw = spec_of(TrajectoryKind::kRandomWaypoints, 12, 12);
  rw.waypoints = {2, 8};
  rw.box = {{-5, 5}, {-5, 5}, {0.5, 3}};
  rw.yaw = {-3.1, 3.1};
  rw.max_speed = 2.5;
  rw.max_acceleration = 6;
  rw.duration = 5;
  out.emplace_back(rw);
  TrajectoryFamilySpec poly = spec_of(TrajectoryKind::kPolynomial, 6, 8);
  poly.polynomial_waypoints = {
      {Vec3(0, 0, 1), 0.0}, {Vec3(2, 1, 1.5), {}}, {Vec3(3, -1, 2), 2.0}, {Vec3(0, 0, 1), -2.5}};
  poly.segment_times = {1.2, 2.0, 0.9};
  poly.jitter = 0.3;
  out.emplace_back(poly);
  return out;
}

TEST(TrajectoryGenerators, DerivativesMatchFiniteDifferencesOverRandomFamilies) {
  SplitMix64 times(99);
  for (const TrajectoryFamily& fam : random_families()) {
    for (int i = 0; i < fam.count(); ++i) {
      const auto tr = fam.make(i);
      const auto* poly = dynamic_cast<const PolynomialTrajectory*>(tr.get());
      for (int k = 0; k < 25; ++k) {
        double t = times.uniform(0.01, tr->duration() - 0.01);
        if (poly) {
          // Stay 1e-3 away from the ends of the flight: snap jumps to zero where the hold
          // begins. Joins inside are C6 and need no such care.
          if (t >= poly->knots().back() - 1e-3) continue;
        }
        expect_consistent_derivatives(*tr, t, fam.describe(i));
      }
    }
  }
}

TEST(TrajectoryGenerators, VelocityYawFacesTheVelocityContinuously) {
  const CircleTrajectory cw(1.5, -2.0, 1, 20, 0, 0, YawMode::kVelocity);
  const CircleTrajectory ccw(1.5, 2.0, 1, 20, 0, 0, YawMode::kVelocity);
  const LemniscateTrajectory lem(2.0, 6.0, 1, 20, 0, 0, YawMode::kVelocity);
  const Trajectory* all[] = {&cw, &ccw, &lem};
  for (const Trajectory* tr : all) {
    double previous = tr->sample(0).yaw;
    for (double t = 0; t < 20; t += 0.01) {
      const ReferenceSample r = tr->sample(t);
      const double heading = std::atan2(r.v(1), r.v(0));
      EXPECT_NEAR(std::remainder(r.yaw - heading, 2 * M_PI), 0.0, 1e-12) << t;
      // Continuous: no 2 pi jumps between samples 10 ms apart.
      EXPECT_LT(std::abs(r.yaw - previous), 0.2) << t;
      previous = r.yaw;
      if (t > 0.05) expect_consistent_derivatives(*tr, t, "yaw");
    }
  }
}

TEST(TrajectoryGenerators, ExistingCircleAndLineAreUnchangedAndYawFree) {
  const CircleTrajectory circle(2.0, 2.0, 1.0, 10.0);
  const ReferenceSample r = circle.sample(0.7);
  EXPECT_DOUBLE_EQ(r.p(0), 2.0 * std::cos(0.7));
  EXPECT_DOUBLE_EQ(r.v(1), 2.0 * std::cos(0.7));
  EXPECT_EQ(r.yaw, 0.0);
  EXPECT_EQ(r.yaw_rate, 0.0);
  const BackAndForthLine line(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, 10.0);
  EXPECT_EQ(line.sample(0.3).yaw, 0.0);
}

TEST(PolynomialTrajectory, OneSegmentIsTheReportsRestToRestPolynomial) {
  const Vec3 from(1, -2, 0.5), to(3, 2, 1.5);
  const PolynomialTrajectory poly = PolynomialTrajectory::rest_to_rest(from, to, 1.7);
  const BackAndForthLine line(from, to - from, 1.7, 1.7);
  for (double t = 0; t <= 1.7; t += 0.05) {
    const ReferenceSample a = poly.sample(t), b = line.sample(t);
    EXPECT_LT((a.p - b.p).norm(), 1e-11) << t;
    EXPECT_LT((a.v - b.v).norm(), 1e-10) << t;
    EXPECT_LT((a.a - b.a).norm(), 1e-9) << t;
    EXPECT_LT((a.j - b.j).norm(), 1e-8) << t;
    EXPECT_LT((a.s - b.s).norm(), 1e-7) << t;
  }
}

TEST(PolynomialTrajectory, ReportExamplesCoverTheirDistanceInTheirTime) {
  const PolynomialTrajectory sim = report_rest_to_rest(ReportExample::kFourMetersIn1_5s);
  const PolynomialTrajectory hw = report_rest_to_rest(ReportExample::kTwoAndAHalfMetersIn1_3s);
  EXPECT_DOUBLE_EQ(sim.duration(), 1.5);
  EXPECT_DOUBLE_EQ(hw.duration(), 1.3);
  EXPECT_NEAR((sim.sample(1.5).p - sim.sample(0).p).norm(), 4.0, 1e-12);
  EXPECT_NEAR((hw.sample(1.3).p - hw.sample(0).p).norm(), 2.5, 1e-12);
  // Peak speed of the profile at mid-flight: 35/16 L / T.
  EXPECT_NEAR(sim.sample(0.75).v.norm(), 35.0 / 16.0 * 4.0 / 1.5, 1e-10);
  EXPECT_NEAR(hw.peaks(1000).speed, 35.0 / 16.0 * 2.5 / 1.3, 1e-6);
}

std::vector<Waypoint> random_waypoints(SplitMix64& rng, int n) {
  std::vector<Waypoint> w(n);
  for (Waypoint& wp : w) {
    wp.p = Box{{-4, 4}, {-4, 4}, {0.5, 3}}.draw(rng);
    wp.yaw = rng.uniform(-3.1, 3.1);
  }
  return w;
}

TEST(PolynomialTrajectory, HitsWaypointsRestsAtEndsAndIsC6AtJoins) {
  SplitMix64 rng(4);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = rng.uniform_int(2, 9);
    const std::vector<Waypoint> w = random_waypoints(rng, n);
    std::vector<double> T(n - 1);
    for (double& x : T) x = rng.uniform(0.3, 3.0);
    const PolynomialTrajectory poly(w, T);
    const auto& kn = poly.knots();
    for (int k = 0; k < n; ++k) {
      const ReferenceSample r = poly.sample(kn[k]);
      EXPECT_LT((r.p - w[k].p).norm(), 1e-9) << trial << " waypoint " << k;
      EXPECT_NEAR(std::remainder(r.yaw - *w[k].yaw, 2 * M_PI), 0, 1e-9);
      if (k > 0) {
        EXPECT_LE(std::abs(poly.waypoint_yaw()[k] - poly.waypoint_yaw()[k - 1]), M_PI);
      }
    }
    for (double t : {0.0, kn.back()}) {
      const ReferenceSample r = poly.sample(t);
      EXPECT_LT(r.v.norm() + r.a.norm() + r.j.norm(), 1e-8) << trial << " end " << t;
      EXPECT_LT(std::abs(r.yaw_rate) + std::abs(r.yaw_acc), 1e-8);
    }
    // Both neighbours evaluated at each join: equal up to the 6th derivative.
    for (int i = 0; i + 1 < poly.segments(); ++i) {
      for (int axis = 0; axis < 4; ++axis) {
        for (int d = 0; d <= 6; ++d) {
          const double a = poly.segment_derivative(i, axis, d, kn[i + 1]);
          const double b = poly.segment_derivative(i + 1, axis, d, kn[i + 1]);
          const double scale = std::pow(std::min(T[i], T[i + 1]), -d) * 10;
          EXPECT_NEAR(a, b, 1e-9 * scale)
              << trial << " join " << i << " axis " << axis << " order " << d;
        }
      }
    }
  }
}

// Simpson's rule over [a, b] with n (even) intervals.
double integrate(const std::function<double(double)>& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int k = 1; k < n; ++k) s += (k % 2 ? 4 : 2) * f(a + k * h);
  return s * h / 3;
}

TEST(PolynomialTrajectory, IsStationaryForTheSnapCost) {
  // The minimum of J(p) = int |p''''|^2 over the admissible set makes the first variation
  // vanish: int p'''' phi'''' dt = 0 for every phi that is zero at the waypoint times and
  // at rest at the ends. phi = sin^4(pi t / T) (uniform segment times T) is one: zero of
  // order 4 at every knot. A merely C4 interpolant fails this.
  SplitMix64 rng(17);
  const std::vector<Waypoint> w = random_waypoints(rng, 6);
  const double T = 1.3;
  const PolynomialTrajectory poly(w, std::vector<double>(5, T));
  const double k = M_PI / T;
  for (int variant = 0; variant < 2; ++variant) {
    // Fourth derivative of phi(t) = sin^4(k t) * g(t), g = 1 or g = t, by the closed form
    // sin^4 = (3 - 4 cos 2kt + cos 4kt) / 8.
    auto phi4 = [&](double t) {
      const double c2 = -4.0 / 8 * std::pow(2 * k, 4) * std::cos(2 * k * t),
                   c4 = 1.0 / 8 * std::pow(4 * k, 4) * std::cos(4 * k * t);
      if (variant == 0) return c2 + c4;
      // (t f)'''' = t f'''' + 4 f''' with f''' of the same cosines.
      const double d3 = -4.0 / 8 * std::pow(2 * k, 3) * std::sin(2 * k * t) +
                        1.0 / 8 * std::pow(4 * k, 3) * std::sin(4 * k * t);
      return t * (c2 + c4) + 4 * d3;
    };
    for (int axis = 0; axis < 3; ++axis) {
      double inner = 0, norm_p = 0, norm_phi = 0;
      for (int i = 0; i < poly.segments(); ++i) {
        const double a = poly.knots()[i], b = poly.knots()[i + 1];
        auto p4 = [&](double t) { return poly.segment_derivative(i, axis, 4, t); };
        inner += integrate([&](double t) { return p4(t) * phi4(t); }, a, b, 2000);
        norm_p += integrate([&](double t) { return p4(t) * p4(t); }, a, b, 2000);
        norm_phi += integrate([&](double t) { return phi4(t) * phi4(t); }, a, b, 2000);
      }
      EXPECT_LT(std::abs(inner), 1e-7 * std::sqrt(norm_p * norm_phi))
          << "variant " << variant << " axis " << axis;
    }
  }
}

TEST(PolynomialTrajectory, FitWithinLimitsRespectsAndReachesTheBounds) {
  SplitMix64 rng(23);
  for (int trial = 0; trial < 15; ++trial) {
    const std::vector<Waypoint> w = random_waypoints(rng, rng.uniform_int(2, 8));
    const double vmax = rng.uniform(0.5, 4), amax = rng.uniform(1, 10);
    const PolynomialTrajectory poly = fit_within_limits(w, vmax, amax);
    // Independent of the fit's own grid: 0.5 ms steps through sample().
    double v = 0, a = 0;
    for (double t = 0; t <= poly.duration(); t += 5e-4) {
      const ReferenceSample r = poly.sample(t);
      v = std::max(v, r.v.norm());
      a = std::max(a, r.a.norm());
    }
    EXPECT_LE(v, vmax * (1 + 1e-9)) << trial;
    EXPECT_LE(a, amax * (1 + 1e-9)) << trial;
    // Not slower than it must be: one of the bounds is (nearly) active.
    EXPECT_GT(std::max(v / vmax, a / amax), 0.999) << trial;
  }
  EXPECT_THROW(fit_within_limits({{Vec3::Zero(), {}}, {Vec3::Ones(), {}}}, 0, 1),
               std::invalid_argument);
}

TEST(PolynomialTrajectory, HoldsAtRestOutsideItsFlight) {
  SplitMix64 rng(2);
  const PolynomialTrajectory poly(random_waypoints(rng, 4), {1, 2, 1.5}, 10);
  EXPECT_DOUBLE_EQ(poly.duration(), 10);
  const ReferenceSample end = poly.sample(4.5);
  for (double t : {4.5 + 1e-9, 7.0, 10.0, 50.0, 1e9}) {
    const ReferenceSample r = poly.sample(t);
    EXPECT_EQ(r.p, end.p);
    EXPECT_EQ(r.v.norm() + r.a.norm() + r.j.norm() + r.s.norm(), 0.0);
    EXPECT_EQ(r.yaw, end.yaw);
  }
  const ReferenceSample before = poly.sample(-3);
  EXPECT_EQ(before.p, poly.sample(0).p);
  EXPECT_EQ(before.v.norm(), 0.0);
  expect_finite(poly.sample(std::nan("")), "NaN time");
  EXPECT_THROW(PolynomialTrajectory({{Vec3::Zero(), {}}}, {}), std::invalid_argument);
  EXPECT_THROW(PolynomialTrajectory({{Vec3::Zero(), {}}, {Vec3::Ones(), {}}}, {0.0}),
               std::invalid_argument);
  EXPECT_THROW(PolynomialTrajectory({{Vec3::Zero(), {}}, {Vec3::Ones(), {}}}, {1, 2}),
               std::invalid_argument);
}

TEST(StepTrajectory, HoldsEachSetpointWithZeroDerivatives) {
  const StepTrajectory step({{0, Vec3(0, 0, 1), 0}, {2, Vec3(1, 0, 1), 0.5}, {3, Vec3(1, 2, 2), 1}},
                            5);
  EXPECT_EQ(step.sample(-1).p, Vec3(0, 0, 1));
  EXPECT_EQ(step.sample(1.999).p, Vec3(0, 0, 1));
  EXPECT_EQ(step.sample(2).p, Vec3(1, 0, 1));
  EXPECT_EQ(step.sample(2).yaw, 0.5);
  EXPECT_EQ(step.sample(100).p, Vec3(1, 2, 2));
  const ReferenceSample r = step.sample(2.5);
  EXPECT_EQ(r.v.norm() + r.a.norm() + r.j.norm() + r.s.norm() + std::abs(r.yaw_rate), 0.0);
  EXPECT_THROW(StepTrajectory({{1, Vec3::Zero(), 0}}, 2), std::invalid_argument);
  EXPECT_THROW(StepTrajectory({{0, Vec3::Zero(), 0}, {0, Vec3::Ones(), 0}}, 2),
               std::invalid_argument);
}

TEST(TrajectoryGenerators, EveryFamilyMemberIsFiniteLongAfterItsEnd) {
  std::vector<TrajectoryFamily> fams = random_families();
  TrajectoryFamilySpec step = spec_of(TrajectoryKind::kStep, 5, 1);
  step.steps = {1, 6};
  step.hold = {0.5, 3};
  fams.emplace_back(step);
  for (const TrajectoryFamily& fam : fams)
    for (int i = 0; i < fam.count(); ++i) {
      const auto tr = fam.make(i);
      for (double t : {0.0, tr->duration(), tr->duration() + 0.37, tr->duration() + 1e4})
        expect_finite(tr->sample(t), fam.describe(i));
    }
}

TEST(SplitMix64, MatchesTheReferenceSequence) {
  // Reference outputs of SplitMix64 from state 0 (Vigna's splitmix64.c).
  SplitMix64 rng(0);
  EXPECT_EQ(rng.next(), 0xe220a8397b1dcdafULL);
  EXPECT_EQ(rng.next(), 0x6e789e6aa1b965f4ULL);
  EXPECT_EQ(rng.next(), 0x06c45d188009454fULL);
  SplitMix64 u(1);
  for (int k = 0; k < 10000; ++k) {
    const double x = u.uniform();
    ASSERT_TRUE(x >= 0 && x < 1);
    const int n = u.uniform_int(-2, 3);
    ASSERT_TRUE(n >= -2 && n <= 3);
  }
}

TEST(TrajectoryFamily, MembersArePureFunctionsOfSpecAndIndex) {
  for (const TrajectoryFamily& fam : random_families()) {
    TrajectoryFamilySpec bigger = fam.spec();
    bigger.count = 3 * fam.count();
    const TrajectoryFamily big(bigger);
    std::vector<ReferenceSample> first;
    // Made in reverse order, from a family of another size: the same members, bit for bit.
    for (int i = fam.count() - 1; i >= 0; --i) {
      const auto a = fam.make(i), b = big.make(i), c = fam.make(i);
      EXPECT_EQ(fam.describe(i), big.describe(i));
      for (double t : {0.1, 0.77, 3.3}) {
        const ReferenceSample ra = a->sample(t), rb = b->sample(t), rc = c->sample(t);
        EXPECT_EQ(ra.p, rb.p);
        EXPECT_EQ(ra.s, rb.s);
        EXPECT_EQ(ra.yaw, rb.yaw);
        EXPECT_EQ(ra.p, rc.p);
      }
    }
    // Different members differ (the streams are independent).
    EXPECT_NE(fam.describe(0), fam.describe(1));
    EXPECT_THROW(fam.make(fam.count()), std::out_of_range);
    EXPECT_THROW(fam.make(-1), std::out_of_range);
  }
  // Frozen values: changing the stream derivation or the draw order changes every build made
  // from a seed, which must be a deliberate decision.
  SplitMix64 stream = member_stream(11, 2);
  EXPECT_EQ(stream.next(), 5166498723769592679ULL);
  TrajectoryFamilySpec s = spec_of(TrajectoryKind::kCircle, 4, 11);
  s.radius = {0.5, 3.0};
  s.speed = {0.5, 2.5};
  EXPECT_EQ(TrajectoryFamily(s).describe(2),
            "circle[2] radius=1.2 speed=2.135 height=1 center=(0,0) yaw=constant 0");
}

TEST(TrajectoryFamily, RejectsSpecsThatCannotMakeMembers) {
  TrajectoryFamilySpec s;
  s.count = 0;
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
  s = spec_of(TrajectoryKind::kPolynomial, 1, 0);
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
  s = spec_of(TrajectoryKind::kCsv, 2, 0);
  s.files = {"a.csv"};
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
  s = spec_of(TrajectoryKind::kRandomWaypoints, 1, 0);
  s.waypoints = {1, 3};
  EXPECT_THROW(TrajectoryFamily{s}, std::invalid_argument);
}

}  // namespace
}  // namespace epc::compiler
