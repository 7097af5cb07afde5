// The onboard controllers behind one interface (epc/flight/*_controller.hpp): the plain MPC
// against the finite-horizon LQR where no constraint is active and within its boxes where
// they are, the input feedforward on a reference the model can fly exactly, EPC equal to the
// exact MPC on the flights its database was grown from, the PD law, non-finite estimates
// answered as failed ticks with a finite command, and no allocation per tick.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <random>

#include "epc/flight/epc_controller.hpp"
#include "epc/flight/mpc_controller.hpp"
#include "epc/flight/observer_wrapper.hpp"
#include "epc/flight/pd_controller.hpp"
#include "epc/flight/trajectory_manager.hpp"
#include "epc/learn/luenberger.hpp"
#include "support/alloc_counter.hpp"
#include "support/flight_problems.hpp"

namespace epc::flight {
namespace {

using test::kFlightDt;
using test::outer_loop_data;
using test::step_double_integrator;

// The first gain of the finite-horizon LQR of the MPC's cost, sum_k x_{k+1}' Q x_{k+1} +
// u_k' R u_k, by the backward Riccati recursion (S_N = 0; P = Q + S_{k+1};
// K = (R + B'PB)^-1 B'PA; S_k = A'P(A - BK)): the unconstrained MPC's command is -K_0 x.
Mat lqr_first_gain(const MpcProblem& p) {
  Mat S = Mat::Zero(p.nx, p.nx), K;
  for (int k = p.N - 1; k >= 0; --k) {
    const Mat P = p.Q[static_cast<std::size_t>(k)] + S;
    const Mat& R = p.R[static_cast<std::size_t>(k)];
    K = (R + p.B.transpose() * P * p.B).ldlt().solve(p.B.transpose() * P * p.A);
    S = p.A.transpose() * P * (p.A - p.B * K);
  }
  return K;
}

TEST(FlightControllers, MpcEqualsTheFiniteHorizonLqrWhereNoConstraintIsActive) {
  const DatabaseData d = outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  const Mat K = lqr_first_gain(d.problem);
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, Vec3(0.3, -0.2, 1.0), 0.0);  // a hold: zero velocity and acceleration
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 0.05);
  Vec x(6), u(3), e(6);
  for (int trial = 0; trial < 50; ++trial) {
    for (int i = 0; i < 6; ++i) x(i) = n(rng);
    x.head<3>() += Vec3(0.3, -0.2, 1.0);
    ASSERT_EQ(mpc.command(x, ref, 0.0, u).outcome, TickOutcome::kOptimal);
    e = x;
    e.head<3>() -= Vec3(0.3, -0.2, 1.0);
    const Vec lqr = -K * e;
    EXPECT_LT((u - lqr).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
  }
}

TEST(FlightControllers, MpcStaysWithinItsBoxesOnLongSteps) {
  const DatabaseData d = outer_loop_data();
  MpcController mpc(d, FeedforwardSwitch{});
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, Vec3::Zero(), 0.0);
  ref.push_step(0.0, Vec3(4.0, -3.0, 2.0), 0.0, 0.0);
  Vec x = Vec::Zero(6), u(3);
  double max_speed = 0, max_acc = 0;
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(mpc.command(x, ref, k * kFlightDt, u).outcome, TickOutcome::kOptimal) << k;
    max_acc = std::max(max_acc, u.cwiseAbs().maxCoeff());
    step_double_integrator(x, u, kFlightDt);
    max_speed = std::max(max_speed, x.segment<3>(3).cwiseAbs().maxCoeff());
  }
  // The plant is the model: the first predicted step's velocity box holds exactly.
  EXPECT_LE(max_speed, test::kFlightMaxSpeed + 1e-9);
  EXPECT_GT(max_speed, 0.99 * test::kFlightMaxSpeed);  // the box was active
  EXPECT_LE(max_acc, test::kFlightMaxAcceleration + 1e-9);
  EXPECT_LT((x.head<3>() - Vec3(4.0, -3.0, 2.0)).norm(), 1e-3);
  EXPECT_EQ(mpc.counters().ticks, 100);
  EXPECT_EQ(mpc.counters().optimal, 100);
}

// A constant-acceleration reference is a trajectory of the model: on it, with the input
// feedforward, the cost can be zero and the unique optimum is the reference's acceleration.
// Without it the weights pull the input towards zero.
TEST(FlightControllers, InputFeedforwardFliesAModelTrajectoryExactly) {
  const DatabaseData d = outer_loop_data();
  const Vec3 a(0.2, -0.15, 0.1), v0(0.1, 0.2, -0.1), p0(1, 2, 3);
  PolynomialPiece piece;
  piece.duration = 10.0;
  for (int i = 0; i < 3; ++i) {
    piece.coefficients[i][0] = p0(i);
    piece.coefficients[i][1] = v0(i);
    piece.coefficients[i][2] = 0.5 * a(i);
  }
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, p0, 0.0);
  // The hold ends at t = 0 and the piece starts from its state: connector only if they differ.
  ASSERT_EQ(ref.push_step(0.0, p0, 0.0, 1e-9), QueueStatus::kAccepted);
  ASSERT_EQ(ref.push_polynomial(0.0, piece), QueueStatus::kAccepted);
  const double t = ref.start(ref.size() - 1) + 2.0;  // |v| within the box
  const double tau = t - ref.start(ref.size() - 1);
  Vec x(6), u(3);
  x.head<3>() = p0 + v0 * tau + 0.5 * a * tau * tau;
  x.tail<3>() = v0 + a * tau;
  FeedforwardSwitch on, off;
  off.input = false;
  MpcController with(d, on), without(d, off);
  ASSERT_EQ(with.command(x, ref, t, u).outcome, TickOutcome::kOptimal);
  EXPECT_LT((u - a).cwiseAbs().maxCoeff(), 1e-9);
  ASSERT_EQ(without.command(x, ref, t, u).outcome, TickOutcome::kOptimal);
  EXPECT_GT((u - a).cwiseAbs().maxCoeff(), 0.005);
}

TEST(FlightControllers, EpcEqualsTheExactMpcOnTheFlightsItsDatabaseWasGrownFrom) {
  const std::unique_ptr<Database> db = test::grown_database(12, 11);
  ASSERT_GT(db->controllers(), 1);
  EpcController epc(*db, FeedforwardSwitch{});
  MpcController mpc(db->data(), FeedforwardSwitch{});
  // The same seeded flights, flown by the EPC; the exact MPC evaluated at every state.
  std::mt19937 rng(11);
  TrajectoryManager ref(8, ConnectorLimits{});
  Vec x(6), u(3), u_exact(3);
  long ticks = 0;
  for (int f = 0; f < 12; ++f) {
    x.setZero();
    test::start_seeded_flight(ref, rng, f);
    epc.reset();
    mpc.reset();
    for (int k = 0; k * kFlightDt < 4.0; ++k, ++ticks) {
      const double t = k * kFlightDt;
      // A hit, or where a state a rounding away from the grown one crosses an active-set
      // boundary, the fallback's exact solve: the exact command either way.
      ASSERT_TRUE(epc.command(x, ref, t, u).ok()) << "flight " << f << " tick " << k;
      ASSERT_EQ(mpc.command(x, ref, t, u_exact).outcome, TickOutcome::kOptimal);
      EXPECT_LT((u - u_exact).cwiseAbs().maxCoeff(), 1e-9) << "flight " << f << " tick " << k;
      step_double_integrator(x, u, kFlightDt);
    }
  }
  EXPECT_GE(epc.counters().optimal, ticks * 95 / 100);
  EXPECT_GT(epc.counters().candidates, 0);
}

// Elsewhere than where it was grown, a miss is answered by the database's fallback (an exact
// solve of the block) and still keeps the boxes.
TEST(FlightControllers, EpcMissesAreAnsweredByTheFallback) {
  const std::unique_ptr<Database> db = test::grown_database(1, 3, 0.3);
  EpcController epc(*db, FeedforwardSwitch{});
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, Vec3::Zero(), 0.0);
  ref.push_step(0.0, Vec3(-5.0, 4.0, -3.0), 0.0, 0.0);
  Vec x = Vec::Zero(6), u(3);
  for (int k = 0; k < 60; ++k) {
    ASSERT_TRUE(epc.command(x, ref, k * kFlightDt, u).ok()) << k;
    EXPECT_LE(u.cwiseAbs().maxCoeff(), test::kFlightMaxAcceleration + 1e-9);
    step_double_integrator(x, u, kFlightDt);
  }
  EXPECT_GT(epc.counters().fallback, 0);
}

TEST(FlightControllers, PdIsTheCascadedPositionLaw) {
  const Vec3 kp(6, 5, 4), kd(4, 3, 2);
  FeedforwardSwitch off;
  off.input = false;
  PdController with(kp, kd, FeedforwardSwitch{}), without(kp, kd, off);
  PolynomialPiece piece;  // p = (t^2, -t^3, 2t), a = (2, -6t, 0)
  piece.duration = 5.0;
  piece.coefficients[0][2] = 1.0;
  piece.coefficients[1][3] = -1.0;
  piece.coefficients[2][1] = 2.0;
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, Vec3::Zero(), 0.0);
  ASSERT_EQ(ref.push_step(0.0, Vec3::Zero(), 0.0, 1e-9), QueueStatus::kAccepted);
  ASSERT_EQ(ref.push_polynomial(0.0, piece), QueueStatus::kAccepted);
  const double t0 = ref.start(ref.size() - 1), tau = 0.7, t = t0 + tau;
  const Vec3 p(tau * tau, -tau * tau * tau, 2 * tau), v(2 * tau, -3 * tau * tau, 2),
      a(2, -6 * tau, 0);
  Vec x(6), u(3);
  x << 0.1, 0.2, 0.3, -0.1, 0.4, 0.0;
  const Vec3 law = kp.cwiseProduct(p - x.head<3>()) + kd.cwiseProduct(v - x.tail<3>());
  ASSERT_EQ(without.command(x, ref, t, u).outcome, TickOutcome::kOptimal);
  EXPECT_LT((u - law).cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_EQ(with.command(x, ref, t, u).outcome, TickOutcome::kOptimal);
  EXPECT_LT((u - law - a).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(PdController(Vec3(0, 1, 1), kd, off), std::invalid_argument);
  EXPECT_THROW(PdController(kp, Vec3(-1, 1, 1), off), std::invalid_argument);
}

TEST(FlightControllers, NonFiniteEstimatesAreFailedTicksWithAFiniteCommand) {
  const std::unique_ptr<Database> db = test::grown_database(4, 5);
  EpcController epc(*db, FeedforwardSwitch{});
  MpcController mpc(db->data(), FeedforwardSwitch{});
  PdController pd(Vec3(6, 6, 6), Vec3(4, 4, 4), FeedforwardSwitch{});
  Controller* all[] = {&epc, &mpc, &pd};
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, Vec3(1, 0, 0), 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (Controller* c : all) {
    Vec x = Vec::Zero(6), u(3), good(3);
    ASSERT_TRUE(c->command(x, ref, 0.0, good).ok());
    for (const double bad : {nan, inf, -inf}) {
      for (int i = 0; i < 6; ++i) {
        x.setZero();
        x(i) = bad;
        u.setConstant(123.0);
        EXPECT_EQ(c->command(x, ref, 0.1, u).outcome, TickOutcome::kFailed) << i;
        EXPECT_TRUE(u.allFinite());
      }
    }
    EXPECT_EQ(c->counters().failed, 18);
  }
}

TEST(FlightControllers, NoControllerAllocatesInATick) {
  EPC_REQUIRE_ALLOCATION_COUNTER();
  const std::unique_ptr<Database> db = test::grown_database(1, 3, 0.3);  // misses, too
  EpcController epc(*db, FeedforwardSwitch{});
  MpcController mpc(db->data(), FeedforwardSwitch{});
  PdController pd(Vec3(6, 6, 6), Vec3(4, 4, 4), FeedforwardSwitch{});
  Controller* all[] = {&epc, &mpc, &pd};
  TrajectoryManager ref(8, ConnectorLimits{});
  for (Controller* c : all) {
    ref.reset(0.0, Vec3::Zero(), 0.0);
    ref.push_step(0.0, Vec3(4.0, -6.0, 2.0), 0.0, 0.0);
    Vec x = Vec::Zero(6), u(3);
    x(0) = std::numeric_limits<double>::quiet_NaN();
    test::AllocationCounter count;
    c->command(x, ref, 0.0, u);  // a failed tick
    x(0) = 0.0;
    for (int k = 0; k < 80; ++k) {
      c->command(x, ref, k * kFlightDt, u);
      step_double_integrator(x, u, kFlightDt);
    }
    c->reset();
    c->command(x, ref, 8.0, u);
    EXPECT_EQ(count.stop(), 0u);
  }
  EXPECT_GT(epc.counters().fallback, 0);
}

// The full-state loop (section 2.6.1) through the same controllers: at hover on a hold the
// command is the hover wrench [m g 0 0 0]; off hover, with state feedforward along the last
// plan, EPC grown from the exact MPC's ticks answers as the exact MPC; neither allocates in a
// tick.
TEST(FlightControllers, FullStateControllersHoverAnswerAsTheExactMpcAndDoNotAllocate) {
  const DatabaseData d = test::full_state_data();
  MpcController mpc(d, FeedforwardSwitch{});
  ASSERT_EQ(mpc.state_size(), 12);
  ASSERT_EQ(mpc.input_size(), 4);
  TrajectoryManager ref(8, ConnectorLimits{});
  ref.reset(0.0, Vec3(0.0, 0.0, 1.0), 0.0);
  Vec x = Vec::Zero(12), u(4), hover(4);
  x(2) = 1.0;
  hover << d.vehicle.mass * d.vehicle.gravity, 0, 0, 0;
  ASSERT_EQ(mpc.command(x, ref, 0.0, u).outcome, TickOutcome::kOptimal);
  EXPECT_LT((u - hover).cwiseAbs().maxCoeff(), 1e-9);
  // Seeded states about a step of the reference: the exact MPC's active sets grow a database.
  ref.push_step(0.0, Vec3(0.5, -0.3, 1.2), 0.3, 0.0);
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 0.05);
  std::vector<Vec> states;
  for (int k = 0; k < 60; ++k) {
    Vec s = Vec::Zero(12);
    for (int i = 0; i < 12; ++i) s(i) = n(rng);
    s(2) += 1.0;
    states.push_back(s);
  }
  DatabaseBuilder builder(d);
  MpcController grow(d, FeedforwardSwitch{});
  for (int k = 0; k < 60; ++k) {
    ASSERT_EQ(grow.command(states[static_cast<std::size_t>(k)], ref, 0.025 * k, u).outcome,
              TickOutcome::kOptimal);
    builder.observe(grow.parameters(), grow.active_set());
  }
  std::string error;
  const std::unique_ptr<Database> db = Database::create(builder.finish(), &error);
  ASSERT_TRUE(db) << error;
  EpcController epc(*db, FeedforwardSwitch{});
  MpcController exact(d, FeedforwardSwitch{});
  Vec u_exact(4);
  int compared = 0;
  for (int k = 0; k < 60; ++k) {
    const Vec& s = states[static_cast<std::size_t>(k)];
    ASSERT_TRUE(epc.command(s, ref, 0.025 * k, u).ok()) << k;
    ASSERT_EQ(exact.command(s, ref, 0.025 * k, u_exact).outcome, TickOutcome::kOptimal);
    EXPECT_LT((u - u_exact).cwiseAbs().maxCoeff(), 1e-8 * (1 + u_exact.norm())) << k;
    ++compared;
  }
  EXPECT_EQ(compared, 60);
  EXPECT_GT(epc.counters().optimal, 50);
  if (test::allocation_counter_available()) {
    test::AllocationCounter count;
    for (int k = 0; k < 60; ++k) {
      const Vec& s = states[static_cast<std::size_t>(k)];
      epc.command(s, ref, 1.5 + 0.025 * k, u);
      exact.command(s, ref, 1.5 + 0.025 * k, u);
    }
    EXPECT_EQ(count.stop(), 0u);
  }
}

// What the observer should converge to: c~ += B a_d with the true a_d (chapter 4's model).
class KnownDisturbance final : public ParameterAdjustment {
 public:
  KnownDisturbance(const MpcProblem& p, const Vec3& a) : B_(p.B), a_(a) {}
  void apply(const Vec&, MpcParameters& theta) noexcept override { theta.c += B_ * a_; }
  void applied(ConstVecRef) noexcept override {}

 private:
  Mat B_;
  Vec a_;
};

// The observer wrapper (fig. 5.1) on a constant acceleration disturbance the model does not
// know: the Luenberger observer's estimate converges to it, and the MPC then flies as one that
// knows the disturbance exactly (the hover offset that remains is the cost's own trade-off
// between the input and the position error), far closer than without the observer.
TEST(FlightControllers, TheObserverWrapperLearnsAConstantDisturbance) {
  const DatabaseData d = outer_loop_data();
  const Vec3 disturbance(0.6, -0.4, 0.3);  // m/s^2, e.g. a steady wind and a thrust error
  const Vec3 target(0.5, 0.5, 1.0);
  TrajectoryManager ref(4, ConnectorLimits{});
  ref.reset(0.0, target, 0.0);
  auto fly = [&](ParameterAdjustment* adjustment) {
    MpcController mpc(d, FeedforwardSwitch{});
    mpc.set_adjustment(adjustment);
    Vec x = Vec::Zero(6), u(3), pushed(3);
    x.head<3>() = target;
    for (int k = 0; k < 300; ++k) {
      EXPECT_TRUE(mpc.command(x, ref, k * kFlightDt, u).ok());
      pushed = u + disturbance;  // the plant adds what the model misses
      step_double_integrator(x, pushed, kFlightDt);
    }
    return Vec3(x.head<3>() - target);
  };
  const Vec3 blind = fly(nullptr);
  KnownDisturbance oracle(d.problem, disturbance);
  const Vec3 known = fly(&oracle);
  LuenbergerConfig lc;
  lc.input_size = 9;
  lc.output_size = 3;
  lc.gain = Vec::Constant(3, 0.2);
  LuenbergerObserver observer(lc);
  ObserverWrapper wrapper(observer, d.problem, 2, kFlightDt, 0.0);
  const Vec3 learned = fly(&wrapper);
  EXPECT_LT((wrapper.estimate() - disturbance).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((learned - known).cwiseAbs().maxCoeff(), 1e-9);
  for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(known(i)), 0.5 * std::abs(blind(i))) << i;
  EXPECT_THROW(ObserverWrapper(observer,
                               MpcProblem::create(Mat::Identity(2, 2), Mat::Identity(2, 1), 3, 0.1),
                               2, 0.1, 0.0),
               std::invalid_argument);
}

}  // namespace
}  // namespace epc::flight
