#pragma once
// Run-time QP parameters of the outer-loop (position) MPC, eq. 2.25-2.30: the translational
// model x = [p v], input the gravity-compensated acceleration, in deviation coordinates about
// the current estimate (x_0 = 0 in the QP). One implementation for every caller: the onboard
// loop with its own reference, the compiler's simulations with a sampled trajectory.
//
// With the reference sampled at the prediction steps, s_k = (p, v, a)(t + k dt), k = 0..N:
//   r_k    = [p; v](s_{k+1}) - x          state reference of x_{k+1}, k = 0..N-1
//   uref_k = a(s_k)                       input feedforward (eq. 2.27); zero when it is off
//   c      = (A - I) x                    the model's free motion from x
//   gx     = the state bounds about x     (MpcProblem::deviation_state_bounds)
// The input bounds do not depend on the state: gu = MpcProblem::stacked_gu(), set once (or
// tightened by a robust margin), is left as it is.
#include "epc/mpc/condensed.hpp"
#include "epc/mpc/problem.hpp"

namespace epc {

/// One sample of a position reference as the outer loop reads it (world frame, z up).
struct TranslationalReference {
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Vec3 a = Vec3::Zero();
};

/// Forms r, uref, c and gx of `out` (sizes of MpcParameters::nominal(p)) from the estimate
/// `x` (6) at time t and `sample`, a callable double -> TranslationalReference, called N + 1
/// times (t, t + dt, ..., t + N dt) and once per time. Allocates nothing, throws nothing
/// (sizes are the caller's contract).
template <class Sample>
void outer_loop_parameters(const MpcProblem& p, const Vec& x, double t, Sample&& sample,
                           bool input_feedforward, MpcParameters& out) {
  TranslationalReference now = sample(t);
  for (int k = 0; k < p.N; ++k) {
    const TranslationalReference next = sample(t + (k + 1) * p.dt);
    out.r.segment<3>(6 * k) = next.p - x.head<3>();
    out.r.segment<3>(6 * k + 3) = next.v - x.tail<3>();
    if (input_feedforward)
      out.uref.segment<3>(3 * k) = now.a;
    else
      out.uref.segment<3>(3 * k).setZero();  // the weights pull towards zero acceleration
    now = next;
  }
  out.c.noalias() = p.A * x;
  out.c -= x;
  p.deviation_state_bounds(x, out.gx);
}

}  // namespace epc
