// The onboard trajectory manager: joins without jumps, connectors within their limits at every
// instant, derivatives that are derivatives, the analytic rest-to-rest connector, and a queue
// that refuses what does not fit without changing, allocating nothing.
#include "epc/flight/trajectory_manager.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/alloc_counter.hpp"

namespace epc::flight {
namespace {

StateReference at(const TrajectoryManager& m, double t) {
  StateReference r;
  m.sample(t, r);
  return r;
}

PolynomialPiece random_piece(std::mt19937_64& rng, double duration) {
  std::uniform_real_distribution<double> U(-1, 1);
  PolynomialPiece p;
  p.duration = duration;
  for (int ch = 0; ch < 4; ++ch) {
    double scale = 1.0;
    for (int k = 0; k < 8; ++k) {
      p.coefficients[ch][k] = U(rng) * scale;
      scale /= 4.0;  // with durations <= 1.5 s: speeds and accelerations under about 0.7
    }
  }
  return p;
}

// A random mission's worth of pushes on one manager.
TrajectoryManager random_queue(std::mt19937_64& rng, const ConnectorLimits& lim, bool steps) {
  TrajectoryManager m(64, lim);
  std::uniform_real_distribution<double> U(-1, 1);
  m.reset(0.0, Vec3(U(rng), U(rng), 1 + U(rng)), U(rng) * 3);
  double now = 0.0;
  for (int i = 0; i < 12; ++i) {
    now += 0.5 + 0.5 * (U(rng) + 1);
    const int kind = static_cast<int>((U(rng) + 1) * (steps ? 1.5 : 1.0));
    QueueStatus s;
    if (kind == 0)
      s = m.push_hold(now, Vec3(3 * U(rng), 3 * U(rng), 1 + U(rng)), 4 * U(rng), 1 + U(rng));
    else if (kind == 1)
      s = m.push_polynomial(now, random_piece(rng, 1.0 + 0.5 * U(rng)));
    else
      s = m.push_step(now, Vec3(U(rng), U(rng), 1), U(rng), 0.5);
    EXPECT_EQ(s, QueueStatus::kAccepted) << to_string(s);
  }
  return m;
}

TEST(TrajectoryManager, JoinsAreContinuousAndConnectorsStayWithinTheirLimits) {
  ConnectorLimits lim;
  lim.max_speed = 1.5;
  lim.max_acceleration = 3.0;
  lim.max_yaw_rate = 0.8;
  std::mt19937_64 rng(7);
  int connectors = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const TrajectoryManager m = random_queue(rng, lim, false);
    for (int i = 1; i < m.size(); ++i) {
      const double t = m.start(i);
      // Position, velocity, acceleration and yaw, its rate and acceleration continue across
      // each join (the left side a hair before it).
      const StateReference l = at(m, t - 1e-7), r = at(m, t);
      EXPECT_LT((l.p - r.p).norm(), 1e-6) << trial << " " << i;
      EXPECT_LT((l.v - r.v).norm(), 1e-5) << trial << " " << i;
      EXPECT_LT((l.flat.a - r.flat.a).norm(), 1e-4) << trial << " " << i;
      EXPECT_NEAR(l.flat.yaw, r.flat.yaw, 1e-6);
      EXPECT_NEAR(l.flat.yaw_rate, r.flat.yaw_rate, 1e-5);
      if (m.kind(i) != SegmentKind::kConnector) continue;
      ++connectors;
      // Dense samples of the connector: within the limits, or within its boundary values.
      const StateReference a = at(m, m.start(i)), b = at(m, m.end(i));
      for (int k = 0; k <= 4000; ++k) {
        const double tk = m.start(i) + (m.end(i) - m.start(i)) * k / 4000.0;
        const StateReference s = at(m, std::min(tk, m.end(i) - 1e-12));
        for (int ax = 0; ax < 3; ++ax) {
          const double vmax = std::max({lim.max_speed, std::abs(a.v(ax)), std::abs(b.v(ax))});
          const double amax =
              std::max({lim.max_acceleration, std::abs(a.flat.a(ax)), std::abs(b.flat.a(ax))});
          ASSERT_LE(std::abs(s.v(ax)), vmax * (1 + 1e-8)) << trial << " " << i << " " << k;
          ASSERT_LE(std::abs(s.flat.a(ax)), amax * (1 + 1e-8)) << trial << " " << i << " " << k;
        }
        const double wmax =
            std::max({lim.max_yaw_rate, std::abs(a.flat.yaw_rate), std::abs(b.flat.yaw_rate)});
        ASSERT_LE(std::abs(s.flat.yaw_rate), wmax * (1 + 1e-8));
      }
      EXPECT_GE(m.end(i) - m.start(i), lim.min_duration * (1 - 1e-12));
    }
  }
  EXPECT_GT(connectors, 200);
}

TEST(TrajectoryManager, DerivativesAreFiniteDifferencesOfTheReference) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> U(0, 1);
  ConnectorLimits lim;
  for (int trial = 0; trial < 20; ++trial) {
    const TrajectoryManager m = random_queue(rng, lim, false);
    for (int k = 0; k < 50; ++k) {
      const int i = static_cast<int>(U(rng) * (m.size() - 1));
      const double end = std::isfinite(m.end(i)) ? m.end(i) : m.start(i) + 1.0;
      const double h = 1e-5, t = m.start(i) + 2 * h + (end - m.start(i) - 4 * h) * U(rng);
      const StateReference a = at(m, t - h), b = at(m, t + h), c = at(m, t);
      auto fd = [h](const Vec3& lo, const Vec3& hi) { return Vec3((hi - lo) / (2 * h)); };
      EXPECT_LT((fd(a.p, b.p) - c.v).norm(), 1e-6 * (1 + c.v.norm()));
      EXPECT_LT((fd(a.v, b.v) - c.flat.a).norm(), 1e-5 * (1 + c.flat.a.norm()));
      EXPECT_LT((fd(a.flat.a, b.flat.a) - c.flat.j).norm(), 1e-4 * (1 + c.flat.j.norm()));
      EXPECT_LT((fd(a.flat.j, b.flat.j) - c.flat.s).norm(), 1e-3 * (1 + c.flat.s.norm()));
      EXPECT_NEAR((b.flat.yaw - a.flat.yaw) / (2 * h), c.flat.yaw_rate, 1e-6);
      EXPECT_NEAR((b.flat.yaw_rate - a.flat.yaw_rate) / (2 * h), c.flat.yaw_acc, 1e-5);
    }
  }
}

// From rest to rest the connector is the minimum-jerk quintic D (10 s^3 - 15 s^4 + 6 s^5),
// s = tau / T, whose peaks are 1.875 D / T (speed) and 10 / sqrt(3) D / T^2 (acceleration):
// the duration is the first of min_duration 1.05^k that meets both.
TEST(TrajectoryManager, RestToRestConnectorIsTheMinimumJerkQuintic) {
  ConnectorLimits lim;
  lim.max_speed = 1.2;
  lim.max_acceleration = 2.5;
  lim.max_yaw_rate = 100;
  for (double D : {0.01, 0.3, 1.0, 4.0, 25.0}) {
    TrajectoryManager m(8, lim);
    m.reset(0.0, Vec3(0, 0, 1), 0.0);
    ASSERT_EQ(m.push_hold(2.0, Vec3(D, 0, 1), 0.0, 0.0), QueueStatus::kAccepted);
    ASSERT_EQ(m.size(), 3);
    ASSERT_EQ(m.kind(1), SegmentKind::kConnector);
    EXPECT_DOUBLE_EQ(m.start(1), 2.0);
    const double T = m.end(1) - m.start(1);
    double want = lim.min_duration;
    while (!(1.875 * D / want <= lim.max_speed * (1 + 1e-9) &&
             10 / std::sqrt(3.0) * D / (want * want) <= lim.max_acceleration * (1 + 1e-9)))
      want *= 1.05;
    EXPECT_NEAR(T, want, 1e-9 * want) << D;
    for (int k = 0; k <= 20; ++k) {
      const double s = k / 20.0;
      const StateReference r = at(m, 2.0 + s * T);
      EXPECT_NEAR(r.p(0), D * s * s * s * (10 - 15 * s + 6 * s * s), 1e-12 * (1 + D));
      EXPECT_NEAR(r.v(0), D / T * 30 * s * s * (1 - s) * (1 - s), 1e-10 * (1 + D));
      EXPECT_NEAR(r.p(1), 0.0, 1e-15);
    }
    EXPECT_TRUE(std::isinf(m.end_time()));
  }
}

TEST(TrajectoryManager, QueueRefusesWhatDoesNotFitAndAllocatesNothing) {
  ConnectorLimits lim;
  TrajectoryManager m(5, lim);
  m.reset(1.0, Vec3(0, 0, 1), 0.5);
  const StateReference before = at(m, 1.5);
  EXPECT_EQ(before.p, Vec3(0, 0, 1));
  EXPECT_EQ(before.v, Vec3::Zero());
  EXPECT_EQ(before.flat.yaw, 0.5);
  // Non-finite input, negative durations and a target no connector reaches change nothing.
  EXPECT_EQ(m.push_hold(2.0, Vec3(NAN, 0, 1), 0, 1), QueueStatus::kInvalid);
  EXPECT_EQ(m.push_hold(2.0, Vec3(1, 0, 1), 0, -1), QueueStatus::kInvalid);
  EXPECT_EQ(m.push_step(INFINITY, Vec3(1, 0, 1), 0, 1), QueueStatus::kInvalid);
  PolynomialPiece bad;
  bad.duration = 1.0;
  bad.coefficients[2][3] = NAN;
  EXPECT_EQ(m.push_polynomial(2.0, bad), QueueStatus::kInvalid);
  EXPECT_EQ(m.push_hold(2.0, Vec3(1e9, 0, 1), 0, 1), QueueStatus::kUnreachable);
  EXPECT_EQ(m.size(), 1);
  EXPECT_TRUE(std::isinf(m.end_time()));
  int allocations = 0;
  {
    test::AllocationCounter count;
    EXPECT_EQ(m.push_hold(2.0, Vec3(1, 0, 1), 0.5, 1.0), QueueStatus::kAccepted);  // 3 segments
    EXPECT_EQ(m.push_step(3.0, Vec3(1, 1, 1), 0.5, 1.0), QueueStatus::kAccepted);  // 4
    EXPECT_EQ(m.push_hold(4.0, Vec3(2, 1, 1), 0.5, 1.0), QueueStatus::kFull);      // needs 2
    StateReference r;
    for (int k = 0; k < 1000; ++k) m.sample(1.0 + 0.01 * k, r);
    m.advance(100.0);
    allocations = static_cast<int>(count.stop());
  }
  if (test::allocation_counter_available()) {
    EXPECT_EQ(allocations, 0);
  }
  // The open hold was closed at 2.0; the connector, the 1 s hold, then the step at its end.
  EXPECT_EQ(m.size(), 1);  // advanced past everything but the last
  EXPECT_EQ(m.kind(0), SegmentKind::kStep);
  // Past the queue's end: the last point, at rest.
  const StateReference after = at(m, 200.0);
  EXPECT_EQ(after.p, Vec3(1, 1, 1));
  EXPECT_EQ(after.v, Vec3::Zero());
  // Freed segments are reused: the ring takes new pushes.
  EXPECT_EQ(m.push_hold(200.0, Vec3(0, 0, 1), 0.0, 0.0), QueueStatus::kAccepted);
  EXPECT_DOUBLE_EQ(m.start(1), 200.0);
  EXPECT_EQ(at(m, 200.0).p, Vec3(1, 1, 1));
}

// Steps jump on purpose: the reference changes at the step's start, nothing else does.
TEST(TrajectoryManager, StepsJumpAndEverythingElseJoins) {
  std::mt19937_64 rng(9);
  ConnectorLimits lim;
  int steps = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const TrajectoryManager m = random_queue(rng, lim, true);
    for (int i = 1; i < m.size(); ++i) {
      const StateReference l = at(m, m.start(i) - 1e-7), r = at(m, m.start(i));
      if (m.kind(i) == SegmentKind::kStep) {
        ++steps;
        EXPECT_EQ(r.v, Vec3::Zero());
      } else {
        EXPECT_LT((l.p - r.p).norm(), 1e-6);
      }
    }
  }
  EXPECT_GT(steps, 30);
}

// Interrupting a reference: after truncate(now) the queue ends where the reference is at
// `now`, and the next push joins it there with continuous position, velocity and acceleration;
// before `now` nothing changed.
TEST(TrajectoryManager, TruncateInterruptsWithoutAJump) {
  std::mt19937_64 rng(31);
  ConnectorLimits lim;
  for (int trial = 0; trial < 20; ++trial) {
    TrajectoryManager m = random_queue(rng, lim, false);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const double now = m.start(1) + U(rng) * (m.end(m.size() - 1) - m.start(1));
    StateReference before[50];
    for (int k = 0; k < 50; ++k) m.sample(now * k / 50.0, before[k]);
    const StateReference cut = at(m, now);
    m.truncate(now);
    EXPECT_DOUBLE_EQ(m.end_time(), now);
    ASSERT_EQ(m.push_hold(now, Vec3(0.5, -0.5, 1.0), 0.0, 0.0), QueueStatus::kAccepted);
    for (int k = 0; k < 50; ++k) {
      const StateReference r = at(m, now * k / 50.0);
      EXPECT_EQ(r.p, before[k].p);
      EXPECT_EQ(r.v, before[k].v);
    }
    const StateReference joined = at(m, now + 1e-9);
    EXPECT_LT((joined.p - cut.p).norm(), 1e-7) << trial;
    EXPECT_LT((joined.v - cut.v).norm(), 1e-6) << trial;
    EXPECT_LT((joined.flat.a - cut.flat.a).norm(), 1e-5) << trial;
    EXPECT_EQ(at(m, m.end(m.size() - 2) + 1.0).p, Vec3(0.5, -0.5, 1.0));
  }
}

// A waypoint list: each point reached at rest by a connector within the limits and held for
// its dwell; a list with a point no connector reaches, or one that does not fit, leaves the
// queue as it was.
TEST(TrajectoryManager, WaypointsAreReachedAtRestAndHeldForTheirDwell) {
  ConnectorLimits lim;
  lim.max_speed = 1.0;
  TrajectoryManager m(16, lim);
  m.reset(0.0, Vec3(0, 0, 1), 0.0);
  const Waypoint w[] = {
      {Vec3(1, 0, 1), 0.5, 2.0}, {Vec3(1, 1, 1.5), 1.0, 0.0}, {Vec3(0, 1, 1), -0.5, 1.0}};
  ASSERT_EQ(m.push_waypoints(1.0, w, 3), QueueStatus::kAccepted);
  // hold (closed at 1.0), then per waypoint a connector and a hold
  ASSERT_EQ(m.size(), 7);
  for (int i = 0; i < 3; ++i) {
    const int hold = 2 + 2 * i;
    EXPECT_EQ(m.kind(hold - 1), SegmentKind::kConnector);
    EXPECT_EQ(m.kind(hold), SegmentKind::kHold);
    const StateReference r = at(m, m.start(hold));
    EXPECT_LT((r.p - w[i].p).norm(), 1e-12) << i;
    EXPECT_LT(r.v.norm(), 1e-12) << i;
    EXPECT_NEAR(r.flat.yaw, w[i].yaw, 1e-12);
    EXPECT_NEAR(m.end(hold) - m.start(hold), w[i].dwell, 1e-12) << i;  // 0: passed at rest
    // the connector keeps the speed limit
    for (int k = 0; k <= 200; ++k) {
      const double t = m.start(hold - 1) + (m.end(hold - 1) - m.start(hold - 1)) * k / 200.0;
      EXPECT_LE(at(m, t).v.cwiseAbs().maxCoeff(), lim.max_speed * (1 + 1e-9));
    }
  }
  EXPECT_DOUBLE_EQ(m.end_time(), m.start(6) + 1.0);  // the last dwell closes the queue
  // All or none.
  const int size = m.size();
  const double end = m.end_time();
  const Waypoint bad[] = {{Vec3(2, 2, 2), 0.0, 0.0}, {Vec3(1e9, 0, 1), 0.0, 0.0}};
  EXPECT_EQ(m.push_waypoints(1.0, bad, 2), QueueStatus::kUnreachable);
  EXPECT_EQ(m.size(), size);
  EXPECT_EQ(m.end_time(), end);
  EXPECT_EQ(at(m, end + 5.0).p, w[2].p);
  Waypoint many[5];
  EXPECT_EQ(m.push_waypoints(1.0, many, 5), QueueStatus::kFull);
  Waypoint negative[1];
  negative[0].dwell = -1.0;
  EXPECT_EQ(m.push_waypoints(1.0, negative, 1), QueueStatus::kInvalid);
  EXPECT_EQ(m.size(), size);
}

}  // namespace
}  // namespace epc::flight
