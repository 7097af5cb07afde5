// The motion manager (epc/flight/motion_manager.hpp, report chapter 5): the outcome of every
// (mode, event) pair, events refused for their content with a reason and without changing the
// reference, stale and non-finite estimates, geofence breaches and failed controller ticks
// forcing the emergency mode within the tick, timeouts, a whole flight from the ground back to
// the ground, the bounded event queue under concurrent senders, and no allocation in a tick of
// the manager, its trajectory manager or any controller.
#include "epc/flight/motion_manager.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include "epc/flight/epc_controller.hpp"
#include "epc/flight/mpc_controller.hpp"
#include "epc/flight/pd_controller.hpp"
#include "support/alloc_counter.hpp"
#include "support/flight_problems.hpp"

namespace epc::flight {
namespace {

using test::kFlightDt;

MotionConfig test_config() {
  MotionConfig c;
  c.limits.max_speed = 0.8;  // within the MPC's velocity box
  c.limits.max_acceleration = 2.0;
  c.fence_min = Vec3(-5, -5, -0.5);
  c.fence_max = Vec3(5, 5, 5);
  c.takeoff_timeout = 8.0;
  c.land_timeout = 12.0;
  return c;
}

// A manager flying a controller over the exact outer-loop plant at the MPC's period; the
// estimate is the state, stamped at the tick.
struct Rig {
  explicit Rig(Controller& c, const MotionConfig& config = test_config())
      : mm(config, c, Vec3(0.0, 0.0, -0.5)), x(Vec::Zero(6)), u(3) {}

  MotionOutput tick() { return tick_with(x, t); }
  MotionOutput tick_with(const Vec& estimate, double stamp) {
    const MotionOutput out = mm.tick(t, estimate, stamp, u);
    if (out.motors)
      test::step_double_integrator(x, u, kFlightDt);
    else
      x.tail<3>().setZero();  // on the ground
    t += kFlightDt;
    return out;
  }
  bool fly_until(Mode m, int ticks) {
    for (int k = 0; k < ticks && mm.mode() != m; ++k) tick();
    return mm.mode() == m;
  }
  EventAnswer send(const MotionEvent& e) {
    EXPECT_TRUE(mm.post(e));
    tick();
    EventAnswer a;
    EXPECT_TRUE(mm.poll_answer(a));
    EXPECT_EQ(a.id, e.id);
    return a;
  }

  MotionManager mm;
  Vec x, u;
  double t = 0.0;
};

MotionEvent event(EventKind kind, std::uint32_t id = 1) {
  MotionEvent e;
  e.kind = kind;
  e.id = id;
  e.target = Vec3(0.3, 0.2, 1.0);
  if (kind == EventKind::kTakeoff) e.target = Vec3(0.0, 0.0, 1.0);
  e.duration = 5.0;
  // trajectory: 0.1 m/s along x from the hover point for 20 s
  e.piece.duration = 20.0;
  e.piece.coefficients[2][0] = 1.0;
  e.piece.coefficients[0][1] = 0.1;
  return e;
}

// Drives a fresh rig into `m` through events and flight.
void put_in(Rig& r, Mode m) {
  if (m == Mode::kIdle) return;
  if (m == Mode::kEmergency) {  // latched on the ground, where a reset is accepted
    ASSERT_TRUE(r.send(event(EventKind::kEmergency, 900)).accepted);
    ASSERT_EQ(r.mm.mode(), Mode::kEmergency);
    return;
  }
  ASSERT_TRUE(r.send(event(EventKind::kTakeoff, 901)).accepted);
  if (m == Mode::kTakeoff) {  // off the ground, climbing
    for (int k = 0; k < 30 && r.x(2) < 0.3; ++k) r.tick();
    ASSERT_EQ(r.mm.mode(), Mode::kTakeoff);
    ASSERT_GE(r.x(2), 0.3);
    return;
  }
  ASSERT_TRUE(r.fly_until(Mode::kHover, 200));
  if (m == Mode::kHover) return;
  const EventKind k = m == Mode::kTrajectory ? EventKind::kTrajectory
                      : m == Mode::kStep     ? EventKind::kStep
                                             : EventKind::kLand;
  ASSERT_TRUE(r.send(event(k, 902)).accepted);
  ASSERT_EQ(r.mm.mode(), m);
}

constexpr Mode kModes[] = {Mode::kIdle, Mode::kTakeoff, Mode::kHover,    Mode::kTrajectory,
                           Mode::kStep, Mode::kLand,    Mode::kEmergency};
constexpr EventKind kEvents[] = {EventKind::kTakeoff, EventKind::kHold, EventKind::kTrajectory,
                                 EventKind::kStep,    EventKind::kLand, EventKind::kEmergency,
                                 EventKind::kReset};

TEST(MotionManager, EveryModeEventPairHasItsOutcome) {
  // The expected table, written out: the mode each event leads to, or X (refused, the mode
  // stays). Columns: takeoff, hold, trajectory, step, land, emergency, reset.
  constexpr Mode X = static_cast<Mode>(255);
  using M = Mode;
  const Mode expected[kModeCount][kEventCount] = {
      /* idle       */ {M::kTakeoff, X, X, X, X, M::kEmergency, X},
      /* takeoff    */ {X, X, X, X, M::kLand, M::kEmergency, X},
      /* hover      */ {X, M::kHover, M::kTrajectory, M::kStep, M::kLand, M::kEmergency, X},
      /* trajectory */ {X, M::kHover, M::kTrajectory, X, M::kLand, M::kEmergency, X},
      /* step       */ {X, M::kHover, X, X, M::kLand, M::kEmergency, X},
      /* land       */ {X, M::kHover, X, X, X, M::kEmergency, X},
      /* emergency  */ {X, X, X, X, X, X, M::kIdle},
  };
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  int pairs = 0;
  for (int mi = 0; mi < kModeCount; ++mi)
    for (int ei = 0; ei < kEventCount; ++ei) {
      SCOPED_TRACE(std::string(to_string(kModes[mi])) + " + " + to_string(kEvents[ei]));
      Rig r(mpc);
      put_in(r, kModes[mi]);
      ASSERT_EQ(r.mm.mode(), kModes[mi]);
      // The reference one second ahead as it stands, to see that a refusal changes nothing.
      StateReference before, after;
      const double probe = r.t + 1.0;
      r.mm.reference().sample(probe, before);
      const long logged = r.mm.total_transitions();
      const EventAnswer a = r.send(event(kEvents[ei], 7));
      const Mode want = expected[mi][ei];
      EXPECT_EQ(a.kind, kEvents[ei]);
      if (want == X) {
        EXPECT_FALSE(a.accepted);
        EXPECT_EQ(a.refusal, Refusal::kMode);
        EXPECT_GT(std::string(a.reason).size(), 5u);
        EXPECT_EQ(r.mm.mode(), kModes[mi]);
        EXPECT_EQ(r.mm.total_transitions(), logged);
        r.mm.reference().sample(probe, after);
        EXPECT_EQ(after.p, before.p);
        EXPECT_EQ(after.v, before.v);
      } else {
        EXPECT_TRUE(a.accepted) << a.reason;
        EXPECT_EQ(a.refusal, Refusal::kNone);
        EXPECT_EQ(a.mode, want);
        EXPECT_EQ(r.mm.mode(), want);
        if (want != kModes[mi]) {
          ASSERT_EQ(r.mm.total_transitions(), logged + 1);
          const Transition& tr = r.mm.transition(r.mm.transitions() - 1);
          EXPECT_EQ(tr.from, kModes[mi]);
          EXPECT_EQ(tr.to, want);
          EXPECT_EQ(tr.cause, Cause::kEvent);
          EXPECT_EQ(tr.event_id, 7u);
        }
      }
      // The table the manager publishes says the same.
      Mode next;
      const char* reason = nullptr;
      EXPECT_EQ(MotionManager::accepts(kModes[mi], kEvents[ei], &next, &reason), want != X);
      if (want != X) {
        EXPECT_EQ(next, want);
      }
      ++pairs;
    }
  EXPECT_EQ(pairs, kModeCount * kEventCount);
}

TEST(MotionManager, RefusedEventsSayWhyAndChangeNothing) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  Rig r(mpc);
  // Takeoff away from the ground (the vehicle held up by hand): refused.
  r.x(2) = 1.0;
  EventAnswer a = r.send(event(EventKind::kTakeoff));
  EXPECT_EQ(a.refusal, Refusal::kNotOnGround);
  r.x(2) = 0.0;
  MotionEvent below = event(EventKind::kTakeoff);
  below.target.z() = 0.02;
  EXPECT_EQ(r.send(below).refusal, Refusal::kInvalid);
  put_in(r, Mode::kHover);
  StateReference before, after;
  const double probe = r.t + 3.0;
  r.mm.reference().sample(probe, before);
  MotionEvent e = event(EventKind::kHold);
  e.target.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(r.send(e).refusal, Refusal::kInvalid);
  e = event(EventKind::kStep);
  e.target.y() = 6.0;  // outside the fence
  a = r.send(e);
  EXPECT_EQ(a.refusal, Refusal::kGeofence);
  EXPECT_FALSE(a.accepted);
  e = event(EventKind::kTrajectory);
  e.piece.coefficients[0][1] = 0.5;  // reaches x = 10 m: leaves the fence
  EXPECT_EQ(r.send(e).refusal, Refusal::kGeofence);
  e = event(EventKind::kTrajectory);
  e.piece.duration = 0.0;
  EXPECT_EQ(r.send(e).refusal, Refusal::kInvalid);
  // Everything above changed nothing: the same reference, still hovering.
  r.mm.reference().sample(probe, after);
  EXPECT_EQ(after.p, before.p);
  EXPECT_EQ(r.mm.mode(), Mode::kHover);
  // A reset in the air passes the mode table (after an emergency) but not its guard.
  ASSERT_TRUE(r.send(event(EventKind::kEmergency)).accepted);
  a = r.send(event(EventKind::kReset));
  EXPECT_EQ(a.refusal, Refusal::kNotOnGround);
  EXPECT_EQ(r.mm.mode(), Mode::kEmergency);
  // The event queue is bounded: the post that does not fit is refused at once.
  for (std::size_t i = 0; i < MotionManager::kEventQueue; ++i)
    EXPECT_TRUE(r.mm.post(event(EventKind::kHold, static_cast<std::uint32_t>(100 + i))));
  EXPECT_FALSE(r.mm.post(event(EventKind::kHold, 999)));
  // ... and every queued event is answered, in order, events_per_tick per tick.
  for (int k = 0; k < 8; ++k) r.tick();
  for (std::size_t i = 0; i < MotionManager::kEventQueue; ++i) {
    ASSERT_TRUE(r.mm.poll_answer(a));
    EXPECT_EQ(a.id, 100 + i);
    EXPECT_EQ(a.refusal, Refusal::kMode);  // emergency: land and reset first
  }
  EXPECT_FALSE(r.mm.poll_answer(a));
}

TEST(MotionManager, BadEstimatesForceTheEmergencyWithinOneTick) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  int cases = 0;
  for (const Mode m : kModes) {
    if (m == Mode::kEmergency) continue;
    // 0-5: NaN in one entry; 6-11: +inf; 12: stale by 0.06 s; 13: stamped in the future;
    // 14: a non-finite stamp; 15: the wrong size.
    for (int defect = 0; defect < 16; ++defect) {
      SCOPED_TRACE(std::string(to_string(m)) + " defect " + std::to_string(defect));
      Rig r(mpc);
      put_in(r, m);
      Vec x = r.x;
      double stamp = r.t;
      Cause cause = Cause::kEstimateNonFinite;
      if (defect < 6)
        x(defect) = nan;
      else if (defect < 12)
        x(defect - 6) = inf;
      else if (defect == 12) {
        stamp = r.t - 0.06;
        cause = Cause::kEstimateStale;
      } else if (defect == 13) {
        stamp = r.t + 0.01;
        cause = Cause::kEstimateStale;
      } else if (defect == 14)
        stamp = nan;
      else
        x = Vec::Zero(12);
      const MotionOutput out = r.tick_with(x, stamp);
      EXPECT_EQ(out.mode, Mode::kEmergency);
      EXPECT_FALSE(out.from_controller);
      const Transition& tr = r.mm.transition(r.mm.transitions() - 1);
      EXPECT_EQ(tr.to, Mode::kEmergency);
      EXPECT_EQ(tr.cause, cause);
      // Airborne: the blind command; on the ground: the motors stay off.
      if (m == Mode::kIdle) {
        EXPECT_FALSE(out.motors);
        EXPECT_EQ(r.u, Vec::Zero(3));
      } else {
        EXPECT_TRUE(out.motors);
        EXPECT_EQ(r.u, Vec3(0.0, 0.0, -0.5));
      }
      ++cases;
    }
  }
  EXPECT_EQ(cases, 6 * 16);
}

TEST(MotionManager, GeofenceAndFailedControllerTicksForceTheEmergency) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  {
    Rig r(mpc);
    put_in(r, Mode::kHover);
    Vec x = r.x;
    x(0) = 5.01;
    EXPECT_EQ(r.tick_with(x, r.t).mode, Mode::kEmergency);
    EXPECT_EQ(r.mm.transition(r.mm.transitions() - 1).cause, Cause::kGeofence);
    // The emergency descends with the controller to the ground below the reference.
    for (int k = 0; k < 150; ++k) r.tick();
    EXPECT_LT(std::abs(r.x(2)), 0.05);
    EXPECT_FALSE(r.tick().motors);  // touched down: motors off, still latched
    EXPECT_EQ(r.mm.mode(), Mode::kEmergency);
    EXPECT_TRUE(r.send(event(EventKind::kReset)).accepted);
    EXPECT_EQ(r.mm.mode(), Mode::kIdle);
  }
  // A database controller whose parameters are rejected (beyond the artifact's magnitude
  // limits, |r| <= 1e4) fails its tick: the emergency follows in the same tick.
  const std::unique_ptr<Database> db = test::grown_database(4, 5);
  EpcController epc(*db, FeedforwardSwitch{});
  MotionConfig wide = test_config();
  wide.fence_min = Vec3(-1e6, -1e6, -1);
  wide.fence_max = Vec3(1e6, 1e6, 30);
  Rig r(epc, wide);
  put_in(r, Mode::kHover);
  Vec x = r.x;
  x(0) = 2e4;
  const MotionOutput out = r.tick_with(x, r.t);
  EXPECT_EQ(out.tick.outcome, TickOutcome::kFailed);
  EXPECT_EQ(out.mode, Mode::kEmergency);
  EXPECT_FALSE(out.from_controller);
  EXPECT_EQ(r.u, Vec3(0.0, 0.0, -0.5));
  EXPECT_EQ(r.mm.transition(r.mm.transitions() - 1).cause, Cause::kControllerFailed);
}

TEST(MotionManager, TakeoffAndLandingTimeOut) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  Rig r(mpc);
  put_in(r, Mode::kTakeoff);
  // The vehicle does not climb (its estimate stays on the ground): takeoff -> land at the
  // timeout, and the landing touches down at once.
  const Vec ground = Vec::Zero(6);
  while (r.mm.mode() == Mode::kTakeoff && r.t < 20.0) r.tick_with(ground, r.t);
  r.tick_with(ground, r.t);
  EXPECT_EQ(r.mm.mode(), Mode::kIdle);  // land, then touchdown at once
  ASSERT_GE(r.mm.transitions(), 3);
  EXPECT_EQ(r.mm.transition(r.mm.transitions() - 2).cause, Cause::kTimeout);
  EXPECT_EQ(r.mm.transition(r.mm.transitions() - 2).to, Mode::kLand);
  EXPECT_NEAR(r.mm.transition(r.mm.transitions() - 2).time, 8.0, kFlightDt + 1e-9);
  EXPECT_EQ(r.mm.transition(r.mm.transitions() - 1).cause, Cause::kTouchdown);
  // Landing that never reaches the ground (the estimate stuck at 1 m): emergency at the
  // timeout.
  Rig s(mpc);
  put_in(s, Mode::kLand);
  Vec stuck = s.x;
  stuck.tail<3>().setZero();
  const double landing = s.t - kFlightDt;
  while (s.mm.mode() == Mode::kLand && s.t < landing + 20.0) s.tick_with(stuck, s.t);
  EXPECT_EQ(s.mm.mode(), Mode::kEmergency);
  EXPECT_EQ(s.mm.transition(s.mm.transitions() - 1).cause, Cause::kTimeout);
  EXPECT_NEAR(s.mm.transition(s.mm.transitions() - 1).time - landing, 12.0, kFlightDt + 1e-9);
}

// A flight from the ground back to it: takeoff, hover, a trajectory, a step, a landing, with
// the exact MPC on the exact plant; the log holds the modes in order with their causes.
TEST(MotionManager, FliesAWholeMissionAndLandsSoftly) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  Rig r(mpc);
  put_in(r, Mode::kHover);
  MotionEvent traj = event(EventKind::kTrajectory, 2);
  traj.piece.duration = 5.0;
  ASSERT_TRUE(r.send(traj).accepted);
  ASSERT_TRUE(r.fly_until(Mode::kHover, 100));
  MotionEvent step = event(EventKind::kStep, 3);
  step.target = Vec3(0.5, 0.5, 1.5);
  step.duration = 4.0;
  ASSERT_TRUE(r.send(step).accepted);
  ASSERT_TRUE(r.fly_until(Mode::kHover, 60));
  EXPECT_LT((r.x.head<3>() - step.target).norm(), 0.02);  // the step settled
  ASSERT_TRUE(r.send(event(EventKind::kLand, 4)).accepted);
  double vz = 0.0;
  for (int k = 0; k < 200 && r.mm.mode() == Mode::kLand; ++k) {
    vz = r.x(5);
    r.tick();
  }
  ASSERT_EQ(r.mm.mode(), Mode::kIdle);
  EXPECT_LT(std::abs(vz), 0.3);
  EXPECT_LT((r.x.head<2>() - step.target.head<2>()).norm(), 0.05);
  EXPECT_LT(std::abs(r.x(2)), 0.05);
  const Mode modes[] = {Mode::kTakeoff, Mode::kHover, Mode::kTrajectory, Mode::kHover,
                        Mode::kStep,    Mode::kHover, Mode::kLand,       Mode::kIdle};
  const Cause causes[] = {Cause::kEvent, Cause::kArrived,  Cause::kEvent, Cause::kTrajectoryDone,
                          Cause::kEvent, Cause::kStepDone, Cause::kEvent, Cause::kTouchdown};
  ASSERT_EQ(r.mm.transitions(), 8);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(r.mm.transition(i).to, modes[i]) << i;
    EXPECT_EQ(r.mm.transition(i).cause, causes[i]) << i;
    if (i > 0) {
      EXPECT_EQ(r.mm.transition(i).from, modes[i - 1]);
    }
  }
}

TEST(MotionManager, TheTransitionLogIsARing) {
  const DatabaseData d = test::outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  MotionConfig c = test_config();
  c.log_capacity = 4;
  Rig r(mpc, c);
  put_in(r, Mode::kHover);
  for (int i = 0; i < 6; ++i) {  // hover <-> land, 12 transitions more
    ASSERT_TRUE(r.send(event(EventKind::kLand, 10 + i)).accepted);
    ASSERT_TRUE(r.send(event(EventKind::kHold, 20 + i)).accepted);
  }
  EXPECT_EQ(r.mm.total_transitions(), 14);
  ASSERT_EQ(r.mm.transitions(), 4);
  EXPECT_EQ(r.mm.transition(0).event_id, 14u);
  EXPECT_EQ(r.mm.transition(1).event_id, 24u);
  EXPECT_EQ(r.mm.transition(3).event_id, 25u);
  EXPECT_EQ(r.mm.transition(3).to, Mode::kHover);
}

TEST(MotionManager, TheBoundedQueueLosesAndDuplicatesNothingUnderConcurrentSenders) {
  BoundedQueue<std::uint32_t, 16> q;
  constexpr int kSenders = 4, kEach = 20000;
  std::vector<std::thread> senders;
  for (int s = 0; s < kSenders; ++s)
    senders.emplace_back([&q, s] {
      for (int i = 0; i < kEach; ++i)
        while (!q.push(static_cast<std::uint32_t>(s * kEach + i))) std::this_thread::yield();
    });
  std::vector<int> next(kSenders, 0);
  int received = 0;
  while (received < kSenders * kEach) {
    std::uint32_t v;
    if (!q.pop(v)) {
      std::this_thread::yield();
      continue;
    }
    const int s = static_cast<int>(v) / kEach;
    ASSERT_EQ(static_cast<int>(v) % kEach, next[static_cast<std::size_t>(s)]);  // in order
    ++next[static_cast<std::size_t>(s)];
    ++received;
  }
  for (auto& t : senders) t.join();
  std::uint32_t v;
  EXPECT_FALSE(q.pop(v));
  EXPECT_EQ(q.size(), 0u);
}

// The stack's tick allocates nothing: the manager (events, answers, transitions, the
// emergency), its trajectory manager (connectors, steps, truncation) and each controller.
TEST(MotionManager, NothingAllocatesInATick) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const std::unique_ptr<Database> db = test::grown_database(4, 9);
  EpcController epc(*db, FeedforwardSwitch{});
  MpcController mpc(db->data(), FeedforwardSwitch{});
  PdController pd(Vec3(6, 6, 6), Vec3(4, 4, 4), FeedforwardSwitch{});
  Controller* all[] = {&epc, &mpc, &pd};
  for (Controller* c : all) {
    Rig r(*c);
    MotionEvent traj = event(EventKind::kTrajectory, 2);
    traj.piece.duration = 3.0;
    MotionEvent step = event(EventKind::kStep, 3);
    step.duration = 2.0;
    Vec bad = Vec::Zero(6);
    bad(1) = std::numeric_limits<double>::quiet_NaN();
    EventAnswer a;
    test::AllocationCounter count;
    r.mm.post(event(EventKind::kTakeoff));
    r.tick();
    r.fly_until(Mode::kHover, 200);
    r.mm.post(traj);
    r.tick();
    r.fly_until(Mode::kHover, 100);
    r.mm.post(step);
    r.mm.post(event(EventKind::kTakeoff));  // refused
    r.tick();
    r.fly_until(Mode::kHover, 100);
    r.mm.post(event(EventKind::kLand));
    r.tick();
    r.fly_until(Mode::kIdle, 200);
    r.tick_with(bad, r.t);  // emergency on the ground
    r.mm.post(event(EventKind::kReset));
    r.tick();
    while (r.mm.poll_answer(a)) {
    }
    const std::size_t n = count.stop();
    EXPECT_EQ(n, 0u);
    EXPECT_EQ(r.mm.mode(), Mode::kIdle);
    EXPECT_EQ(r.mm.total_transitions(), 10);  // takeoff .. idle, emergency, idle
  }
}

}  // namespace
}  // namespace epc::flight
