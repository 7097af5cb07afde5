#pragma once
// The QP parameters one prediction step ahead, from a tick's parameters and its plan, for
// growth that anticipates (LearningOptions::anticipation_steps): after a miss the worker also
// solves the QPs the vehicle is about to meet if it follows the plan, so that their active
// sets are stored before they are first needed.
//
// In the formers' deviation coordinates (epc/control/outer_loop_parameters.hpp: x_0 = 0 at
// the estimate x, r_k relative to x, c = (A - I) x plus a constant offset, gx_k = gx_nom,k -
// Gx[k] x, gu state-independent), a step of the model with the first input u_0 moves the
// state to x_1 = B u_0 + c (eq. 2.25 with x_0 = 0). The next tick's parameters about x + x_1:
//   r'_k    = r_{k+1} - x_1,  k < N - 1;   r'_{N-1} = 2 r_{N-1} - r_{N-2} - x_1 (the
//             reference continued linearly one step past the horizon)
//   c'      = c + (A - I) x_1
//   uref'_k = uref_{k+1}, the last one held
//   gx'_k   = gx_k - Gx[k] x_1,   gu' = gu
// A prediction only: whatever it yields is an exactly optimal active set at some parameter,
// so a controller stored from it is exact (its check decides where it applies); a wrong
// prediction costs a solve and a table entry, never a wrong command.
#include "epc/mpc/condensed.hpp"
#include "epc/mpc/problem.hpp"

namespace epc {

/// Writes into `next` (sizes of MpcParameters::nominal(problem), allocated by the caller, not
/// `p` itself) the parameters one prediction step after `p` when the plan's first input is
/// `u0` (nu); `x1` (nx) receives the predicted state step. Allocates nothing, throws nothing.
void predict_next_parameters(const MpcProblem& problem, const MpcParameters& p, ConstVecRef u0,
                             double fraction, VecRef x1, MpcParameters& next);

/// The same tick's parameters with the estimate moved by `delta` (nx): r - delta, c + (A - I)
/// delta, gx_k - Gx[k] delta (an estimate error of delta, the reference unchanged).
/// Allocates nothing, throws nothing.
void perturb_parameters(const MpcProblem& problem, const MpcParameters& p, ConstVecRef delta,
                        MpcParameters& next);

}  // namespace epc
