#pragma once
// Fixtures of the onboard flight-stack tests that need nothing of the compiler: the outer-loop
// MPC of a 3-axis double integrator (the outer loop's model, report eq. 2.25) with velocity
// and acceleration boxes, its exact zero-order-hold plant, and a database grown from the exact
// MPC's active sets on seeded flights (report Alg. 3, as the compiler's exploration does).
#include <memory>
#include <random>
#include <string>

#include "epc/db/builder.hpp"
#include "epc/db/database.hpp"
#include "epc/db/database_data.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/flight/mpc_controller.hpp"
#include "epc/flight/trajectory_manager.hpp"

namespace epc::test {

inline constexpr double kFlightDt = 0.1;
inline constexpr double kFlightMaxSpeed = 1.0;
inline constexpr double kFlightMaxAcceleration = 3.0;

/// The outer-loop database data without controllers: N = 8 at dt = 0.1 s, |v| <= 1 m/s and
/// |a| <= 3 m/s^2 per axis, Q = diag(10 10 10 1 1 1), R = 0.1 I.
inline DatabaseData outer_loop_data() {
  const double dt = kFlightDt;
  const Mat I = Mat::Identity(3, 3);
  Mat A = Mat::Identity(6, 6);
  A.block(0, 3, 3, 3) = dt * I;
  Mat B(6, 3);
  B << 0.5 * dt * dt * I, dt * I;
  MpcProblem p = MpcProblem::create(A, B, 8, dt);
  Vec q(6);
  q << 10, 10, 10, 1, 1, 1;
  p.set_weights(q.asDiagonal(), 0.1 * I);
  for (int i = 0; i < 3; ++i) {
    p.add_input_box(i, -kFlightMaxAcceleration, kFlightMaxAcceleration);
    p.add_state_box(3 + i, -kFlightMaxSpeed, kFlightMaxSpeed);
  }
  DatabaseData d;
  d.name = "outer_loop";
  d.model = "outer_loop";
  d.problem = p;
  d.fallback.horizon = 4;
  DatabaseBuilder b(d);
  return b.finish();
}

/// The exact plant of the outer-loop model over one period: x+ = A x + B u.
inline void step_double_integrator(Vec& x, const Vec& u, double dt) {
  x.head<3>() += dt * x.segment<3>(3) + 0.5 * dt * dt * u;
  x.segment<3>(3) += dt * u;
}

/// Seeded flights of the exact MPC from rest to random holds (the trajectory manager's
/// connectors and steps); every tick's optimal active set goes into the database.
/// Flight f of a seeded set, from the origin at rest: a step (even f) or a hold (odd f) to a
/// target drawn uniformly in [-3, 3]^3 from rng.
inline void start_seeded_flight(flight::TrajectoryManager& ref, std::mt19937& rng, int f) {
  std::uniform_real_distribution<double> U(-3, 3);
  ref.reset(0.0, Vec3::Zero(), 0.0);
  const Vec3 target(U(rng), U(rng), U(rng));
  if (f % 2 == 0)
    ref.push_step(0.0, target, 0.0, 0.0);
  else
    ref.push_hold(0.0, target, 0.0, 0.0);
}

inline std::unique_ptr<Database> grown_database(int flights, unsigned seed, double seconds = 4.0) {
  const DatabaseData base = outer_loop_data();
  DatabaseBuilder builder(base);
  flight::MpcController mpc(base, FeedforwardSwitch{});
  std::mt19937 rng(seed);
  flight::TrajectoryManager ref(8, flight::ConnectorLimits{});
  Vec x(6), u(3);
  for (int f = 0; f < flights; ++f) {
    x.setZero();
    start_seeded_flight(ref, rng, f);
    mpc.reset();
    builder.break_chain();
    for (int k = 0; k * kFlightDt < seconds; ++k) {
      const double t = k * kFlightDt;
      if (mpc.command(x, ref, t, u).outcome == flight::TickOutcome::kOptimal)
        builder.observe(mpc.parameters(), mpc.active_set());
      step_double_integrator(x, u, kFlightDt);
    }
  }
  std::string error;
  std::unique_ptr<Database> db = Database::create(builder.finish(), &error);
  if (!db) throw std::runtime_error(error);
  return db;
}

/// The full-state MPC of datasets/problems/full_state.yaml with a shorter horizon (N = 8 at
/// dt = 0.025 s): the rigid body linearized about hover at yaw 0, input [F tau] absolute, the
/// thrust and torque box and the tilt bounds; the default vehicle.
inline DatabaseData full_state_data() {
  DatabaseData d;
  d.name = "full_state";
  d.model = "full_state";
  const FullStateModel model(d.vehicle);
  const DiscreteAffineModel m = discretize(model, Vec::Zero(12), model.hover_input(), 0.025);
  MpcProblem p = MpcProblem::create(m.A, m.B, 8, 0.025);
  Vec q(12), r(4), lo(4), hi(4);
  q << 10, 10, 10, 1, 1, 1, 0.5, 0.5, 2, 0.05, 0.05, 0.2;
  r << 0.01, 0.5, 0.5, 2;
  lo << 5.0, -4.0, -4.0, -0.3;
  hi << 60.0, 4.0, 4.0, 0.3;
  p.set_weights(q.asDiagonal().toDenseMatrix(), r.asDiagonal().toDenseMatrix());
  for (int i = 0; i < 4; ++i) p.add_input_box(i, lo(i), hi(i));
  p.add_state_box(6, -1.3, 1.3);
  p.add_state_box(7, -1.3, 1.3);
  d.problem = p;
  d.fallback.horizon = 4;
  DatabaseBuilder b(d);
  return b.finish();
}

}  // namespace epc::test
