#pragma once
// Closed-loop flight of the outer-loop (position) MPC on the translational model:
// each tick forms the QP parameters from the current state and the reference horizon,
// solves the QP exactly and applies the first input. The simulator with rigid-body
// dynamics and an attitude loop builds on this; this loop is the reference the
// benchmarks and the main job use.
#include <vector>

#include "epc/compiler/trajectory.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc::compiler {

/// QP parameters of one outer-loop tick from `traj` (epc::outer_loop_parameters, the runtime's
/// former, with input feedforward): r_k = [p_ref; v_ref](t + (k + 1) dt) - x, c = (A - I) x,
/// uref_k = a_ref(t + k dt) (eq. 2.27), state bounds about x; gu is left as it is. Writes into
/// `out`, which must have the sizes of MpcParameters::nominal(p).
void outer_loop_parameters(const MpcProblem& p, const Vec& x, const Trajectory& traj, double t,
                           MpcParameters& out);

struct ClosedLoopOptions {
  int steps = 2000;
  double control_period = 0.0;  ///< s; 0 = the prediction step
  bool warm_start = true;
  bool record_parameters = true;
};

struct ClosedLoopResult {
  std::vector<MpcParameters> parameters;  ///< per tick (if recorded)
  std::vector<std::vector<int>> active_sets;
  std::vector<Vec> states;       ///< state before each tick (6)
  std::vector<Vec> commands;     ///< applied input (3)
  std::vector<double> solve_us;  ///< wall time of each QP solve
  std::vector<int> iterations;   ///< solver add/drop steps per tick
  int failures = 0;              ///< ticks whose QP did not return optimal
  Vec3 max_abs_velocity = Vec3::Zero();
  Vec3 max_abs_command = Vec3::Zero();
  Vec3 tracking_mae = Vec3::Zero();  ///< mean |p - p_ref| per axis [m]
};

/// Flies `steps` ticks from x_init along `traj` under the exact MPC, the plant being the
/// double integrator discretized exactly at the control period. Allocates.
ClosedLoopResult run_outer_loop_mpc(const MpcProblem& p, const Trajectory& traj, const Vec& x_init,
                                    const ClosedLoopOptions& options);

/// Median and the given quantile (0..1) of a sample; NaN for an empty one.
double quantile(std::vector<double> values, double q);

}  // namespace epc::compiler
