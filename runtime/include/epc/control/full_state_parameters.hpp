#pragma once
// Run-time QP parameters of the full-state MPC (report sections 2.1.1, 2.3, 2.6.1): one loop,
// state x = [p v phi theta psi w] (eq. 2.1), input u = [F tau] (eq. 2.2), absolute.
//
// The model is nonlinear and its linearization depends on the operating point, yet a database
// stores controllers of one fixed (A, B). The scheme (docs/full_state.md):
//   - Yaw-aligned frame. Position, velocity and yaw are expressed in the world frame rotated by
//     the current yaw psi_0, so the vehicle's own yaw is always 0 there. The dynamics are
//     invariant under rotations about the vertical, so the hover linearization at yaw 0 is the
//     hover linearization at every yaw: one (A, B) serves every heading. Roll, pitch and the
//     body rates do not change under that rotation.
//   - Vertical thrust as the input. The MPC's first input is the vertical component of the
//     thrust, F_v = F cos(phi) cos(theta), and the wrench applied is F = F_v / (cos(phi)
//     cos(theta)) at the estimated attitude (to_wrench). This makes the vertical channel exact
//     at every tilt, which the hover Jacobian (thrust along z_W) is not: tilted at 1 rad, the
//     hover model overestimates the vertical effect of a thrust change by 1 / cos(1) = 1.85x.
//   - Residual in c~. About the current state x_c the model is
//       x' ~ f(x_c, u_h) + Ac (x - x_c) + Bc (u - u_h),
//     with Ac, Bc the hover Jacobians (eq. 2.10-2.11) and u_h = [m g 0 0 0] in the vertical-
//     thrust input (f is evaluated at the true thrust m g / (cos phi cos theta)). In the deviation
//     coordinates of the QP (x_0 = 0) the exact zero-order-hold step is
//       xbar_{k+1} = A xbar_k + B u_k + c,   c = Gamma (f(x_c, u_h) - Bc u_h),
//     Gamma = int_0^dt e^{Ac s} ds. The zeroth-order term is exact at the current state (tilt,
//     rates, gyroscopic coupling); what is approximated is only how the dynamics respond to
//     deviations from it. For the linear outer-loop model this is c = (A - I) x, the same
//     "free motion" term the outer loop uses.
//   - With state feedforward, the residual along a trajectory: step k >= 1 is linearized about
//     a point on the predicted path instead of x_c, and the difference to the single c is
//     folded exactly into r and gx (form's fold_residual). The path is the one the last tick's
//     plan was predicted to fly (set_plan), shifted by the tick; without one (first tick, a
//     database miss) the reference. The tilt references are decomposed at the vehicle's own
//     heading (the yaw drifts on aggressive paths: the yaw torque is small).
// Every quantity is a run-time parameter of the fixed QP, so the same database and Markov
// ordering answer at every operating point.
#include <limits>

#include "epc/control/feedforward.hpp"
#include "epc/dynamics/full_state.hpp"
#include "epc/dynamics/vehicle.hpp"
#include "epc/mpc/condensed.hpp"
#include "epc/mpc/problem.hpp"

namespace epc {

/// One sample of a position reference: position, velocity and the flat output (acceleration,
/// jerk, snap, yaw and its derivatives), world frame, z up.
struct StateReference {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  FlatOutput flat;
};

/// Which feedforward a controller uses (switchable per controller).
///   input: uref_k = the flatness wrench [F tau](t_k) (eq. 2.13, 2.24 and Euler's equation);
///          off: uref_k = the hover input (the weights pull towards hover).
///   state: attitude and body-rate references from flatness (eq. 2.13-2.19); off: level
///          attitude at the reference yaw and zero body rates.
/// Position, velocity and yaw references are the trajectory's in both cases.
///   thrust_limit: the largest total thrust [N] a path is taken to be flyable at, the rotors'
///          limit (full-state model, state feedforward). The residual along the path (form)
///          follows it up to the first predicted step that asks for more; from there the
///          vehicle cannot follow it and the residual at the current state holds. Unlimited by
///          default; the compiler sets it from the vehicle's rotors.
///   along_plan: with state feedforward, take the residual along the last tick's plan rather
///          than along the reference (FullStateParameters::set_plan); the caller passes the plans
///          when this is on. On by default.
struct FeedforwardSwitch {
  bool input = true;
  bool state = true;
  double thrust_limit = std::numeric_limits<double>::infinity();
  bool along_plan = true;
};

class FullStateParameters {
 public:
  /// `problem`: the full-state MPC (nx 12, nu 4) discretized about hover at yaw 0 (what
  /// epc::compiler::build_problem makes for model full_state); `vehicle`: its mass, inertia,
  /// gravity. Allocates; throws nothing (sizes are the caller's contract: valid() says).
  FullStateParameters(const MpcProblem& problem, const VehicleParams& vehicle);

  /// True when the problem has the full-state sizes.
  bool valid() const { return valid_; }

  /// Writes r, c, uref, gx, gu of `out` (sizes of MpcParameters::nominal(problem)) for the
  /// state estimate x (12, world frame, eq. 2.1 order) and the reference at the tick and at
  /// the N prediction steps: refs[k] at t + k dt, k = 0..N (N + 1 samples). Does not allocate.
  void form(ConstVecRef x, const StateReference* refs, const FeedforwardSwitch& feedforward,
            MpcParameters& out);

  /// Maps the MPC's input u = [F_v tau] (4) to the wrench [F tau] at the attitude of the last
  /// form(): F = F_v / (cos(phi) cos(theta)), the cosine product floored at kMinVerticalShare so
  /// that a near-horizontal estimate cannot ask for unbounded thrust. Does not allocate.
  void to_wrench(VecRef u) const { u(0) *= thrust_scale_; }
  /// The vertical thrust [N] the residual c is evaluated at: the previous tick's command
  /// (u(0) of the MPC's input, before to_wrench) in closed loop. Starts at m g (hover);
  /// reset_operating_thrust() returns to it. Does not allocate.
  void set_operating_thrust(double vertical_thrust) { thrust_op_ = vertical_thrust; }
  void reset_operating_thrust() { thrust_op_ = uh_(0); }
  /// The plan the QP returned for the parameters of the last form(): `size` = N nu inputs
  /// [F_v tau], time-major (u_0 first), before to_wrench; `age` [s] the time from that form() to
  /// the next one (the tick period). With state feedforward the next form() takes the residual
  /// along the states the last QP predicted for this plan, `age` later, instead of along the
  /// reference: the deviations the hover Jacobian has to predict are then the plan's changes
  /// from one tick to the next, not the vehicle's distance from the reference. A plan serves one
  /// form(); without one (clear_plan, a database miss, the first tick) the reference is used.
  /// Ignored when the last form() had no state feedforward, `size` is short, `age` is not in
  /// (0, N dt) or the plan is not finite. Does not allocate.
  void set_plan(const double* plan, int size, double age);
  void clear_plan() { plan_valid_ = false; }
  /// True when the last form() took the residual along a plan (set_plan), false when along the
  /// reference or without state feedforward.
  bool used_plan() const { return used_plan_; }
  double operating_thrust() const { return thrust_op_; }
  /// 1 / max(kMinVerticalShare, cos(phi) cos(theta)) of the last form().
  double thrust_scale() const { return thrust_scale_; }
  static constexpr double kMinVerticalShare = 0.2;
  /// How far the next path moves from the last one towards the last plan's prediction. Each
  /// tick is one step of a fixed-point iteration whose Jacobian is the hover one; tilted at
  /// theta the attitude's horizontal authority is sec^2(theta) times the hover one (2.6x at
  /// 0.9 rad), and an undamped step overshoots by that ratio: the iteration contracts for
  /// relaxations below 2 cos^2(theta) (0.77 at 0.9 rad). At 1 the paths oscillated from tick
  /// to tick (ResidualAlongThePlanPredictsTheFlightOffTheReference); by this estimate 0.7
  /// contracts up to about 0.94 rad of tilt (the flights of docs/RESULTS.md reach 1.15 rad).
  static constexpr double kPlanRelaxation = 0.7;

  /// The aligned current state x_c of the last form() (12): what c was computed from.
  const Vec& aligned_state() const { return xc_; }
  /// The reference states of the last form() in the aligned frame (12 x (N + 1); column k is
  /// step k, column 0 unused), roll and pitch at the vehicle's heading and the heading itself
  /// in row 8: with state feedforward, the points the residual is taken along.
  const Mat& reference_states() const { return xhat_; }
  /// Gamma = int_0^dt e^{Ac s} ds (12 x 12).
  const Eigen::Matrix<double, 12, 12>& gamma() const { return gamma_; }

 private:
  void fold_residual(double thrust_limit, MpcParameters& out);
  void plan_path();
  // The path of the last form()'s residual (12 x N+1, aligned, columns 1..N): the plan's
  // predicted path (lin_x_) or the reference (xhat_).
  const Mat& last_path() const { return used_plan_ ? lin_x_ : xhat_; }

  const MpcProblem* problem_;
  VehicleParams vehicle_;
  FullStateModel model_;
  bool valid_ = false;
  using Mat12 = Eigen::Matrix<double, 12, 12>;
  using Vec12 = Eigen::Matrix<double, 12, 1>;
  using Vec4 = Eigen::Matrix<double, 4, 1>;
  Mat Ac_, Bc_, uff_;
  // Fixed-size: the 12 x 12 products of the fold are most of its cost. a12_, b12_ are the
  // problem's A and B.
  Mat12 gamma_ = Mat12::Zero(), a12_ = Mat12::Zero();
  Eigen::Matrix<double, 12, 4> b12_ = Eigen::Matrix<double, 12, 4>::Zero();
  Vec uh_, gu_, u_true_, u_op_;
  double thrust_op_ = 0.0;
  double thrust_scale_ = 1.0;
  Vec xc_, xdot_, d_, xr_, xmid_;
  Mat xhat_;  // the aligned reference states along the horizon (12 x N+1), reference_states()
  // Along a plan, the residual's path (12 x N+1); in either case its inputs (4 x N, the input
  // held over step k).
  Mat lin_x_, lin_u_;
  // The next path, set_plan's relaxation of the last path towards the last plan's prediction:
  // inputs (4 x N) and states (12 x N+1, absolute, in the aligned frame of the form() the plan
  // was solved for, whose yaw was plan_psi0_).
  Mat plan_, plan_x_;
  Mat offsets_;  // the fold's offsets e_1..e_N of the last form() (12 x N)
  Vec12 c0_ = Vec12::Zero();
  double psi0_ = 0.0, plan_psi0_ = 0.0, plan_age_ = 0.0;
  bool folded_ = false, plan_valid_ = false, used_plan_ = false;
};

}  // namespace epc
