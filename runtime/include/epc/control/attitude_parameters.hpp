#pragma once
// Run-time QP parameters of the inner (attitude) MPC of the cascaded controller (report
// sections 2.2, 2.3): state x = [phi theta psi wx wy wz] (ZYX Euler angles, body rates),
// input u = body torques [tau_x tau_y tau_z] (InnerLoopModel).
//
// The database stores controllers of one fixed (A, B): the inner-loop model discretized about
// hover (zero attitude, zero rates; compiler::build_problem). The nonlinear parts of the model,
// the Euler-rate kinematics of eq. 2.9 and the gyroscopic term of eq. 2.8, enter each tick
// through the affine term c~ of eq. 2.25. About the current state x_c the model is
//   x' ~ f(x_c, 0) + Ac (x - x_c) + Bc u,
// with Ac, Bc the hover Jacobians (f is affine in the torque, so Bc is exact everywhere). In the
// deviation coordinates of the QP (xbar = x - x_c, xbar_0 = 0) the exact zero-order-hold step of
// that model is
//   xbar_{k+1} = A xbar_k + B u_k + c,   c = Gamma_d f(x_c, 0),   Gamma_d = int_0^dt e^{Ac s} ds,
// (A = e^{Ac dt}, B = Gamma_d Bc). The zeroth-order term is exact at the current state: the
// one-step prediction x_c + B u_0 + c agrees with the nonlinear flow to O(dt^2). For a linear
// model f(x, 0) = Ac x and c = Gamma_d Ac x = (A - I) x, the outer loop's "free motion" term
// (compiler::outer_loop_parameters).
//
// The remaining parameters (eq. 2.27-2.30):
//   r_k   = x_ref(t + k dt) - x_c, k = 1..N, with the yaw difference wrapped to (-pi, pi] at the
//           first step and continued without jumps over the horizon;
//   uref_k = the feedforward torque at t + k dt, k = 0..N-1 (Euler's equation for the reference
//           body rates and angular acceleration), or zero without input feedforward;
//   gx    = the problem's state bounds shifted to deviation coordinates (gx - Gx x_c,
//           MpcProblem::deviation_state_bounds); gu = the nominal torque bounds.
#include "epc/dynamics/discretize.hpp"  // zoh_integral
#include "epc/dynamics/inner_loop.hpp"
#include "epc/dynamics/vehicle.hpp"
#include "epc/mpc/condensed.hpp"
#include "epc/mpc/problem.hpp"

namespace epc {

/// What the attitude loop is asked to track at one instant.
struct AttitudeTarget {
  Vec3 attitude = Vec3::Zero();    ///< desired [roll pitch yaw] [rad] (ZYX, eq. 2.3)
  Vec3 body_rates = Vec3::Zero();  ///< desired body rates [rad/s] (body frame of the target)
  /// Feedforward torque I alpha_d + w_d x I w_d [N m] (eq. 2.7-2.8 for the desired body rates
  /// w_d and angular acceleration alpha_d): the input reference uref.
  Vec3 torque = Vec3::Zero();
};

/// How the targets enter the inner QP.
struct AttitudeParameterOptions {
  /// uref_k = target torque (the feedforward of section 2.2); false: uref_k = 0 (the input
  /// weight pulls the torques towards zero).
  bool input_feedforward = true;
  /// Body-rate references r_k from the target rates; false: zero rate references (the rate
  /// weight then damps every rotation, the yaw rate included).
  bool rate_reference = true;
  /// Roll and pitch references of the target's thrust axis decomposed at the vehicle's current
  /// yaw instead of the target's: the thrust points where the target asks even while the yaw
  /// lags its reference (false: the target's Euler angles as given).
  bool tilt_at_current_yaw = true;
};

/// Forms MpcParameters of the inner-loop problem; one instance per control thread.
class AttitudeParameters {
 public:
  /// `problem`: the inner-loop MPC (nx 6, nu 3) discretized about hover (what
  /// epc::compiler::build_problem makes for model inner_loop); it must outlive this object.
  /// `vehicle`: its inertia (the problem's B must be the zero-order hold of [0; I^-1]).
  /// Allocates; throws nothing: valid() / error() say whether the problem fits.
  AttitudeParameters(const MpcProblem& problem, const VehicleParams& vehicle,
                     const AttitudeParameterOptions& options = {});

  /// True when the problem has the inner-loop sizes and its A and B are the zero-order hold of
  /// the hover Jacobians of InnerLoopModel(vehicle) at problem.dt (to 1e-9 relative).
  bool valid() const { return error_ == nullptr; }
  /// nullptr when valid(), else a static message naming what does not fit.
  const char* error() const { return error_; }

  /// Writes r, c, uref, gx, gu of `out` (sizes of MpcParameters::nominal(problem)).
  ///   state: the estimate, either the full 12-state (eq. 2.1 ordering; its attitude and body
  ///          rates, entries 6..11, are used) or the 6-state [phi theta psi wx wy wz];
  ///   targets: `count` >= 1 samples at t + j dt, j = 0..count-1 (dt the problem's step):
  ///          targets[0] at the tick (its torque is uref_0), targets[j] for x_j; past the last
  ///          sample the last one is held (count = 1: a constant target).
  /// Returns false, and leaves `out` unchanged, when valid() is false, the state has another
  /// size or a non-finite entry, targets is null or count < 1. Does not allocate.
  bool form(ConstVecRef state, const AttitudeTarget* targets, int count, MpcParameters& out);

  /// The attitude-loop state x_c (6) of the last successful form(): what c was computed from.
  const Vec& current_state() const { return xc_; }
  /// Gamma_d = int_0^dt e^{Ac s} ds (6 x 6) at the hover Jacobian Ac.
  const Mat& gamma() const { return gamma_; }
  const Mat& hover_jacobian() const { return Ac_; }
  const MpcProblem& problem() const { return *problem_; }
  const AttitudeParameterOptions& options() const { return options_; }

 private:
  const MpcProblem* problem_;
  InnerLoopModel model_;
  AttitudeParameterOptions options_;
  const char* error_ = nullptr;
  Mat Ac_, gamma_;
  Vec gu_;
  Vec xc_, xdot_, u0_;
};

}  // namespace epc
