#pragma once
// Explicit Runge-Kutta integration of a dynamics model (simulation / reference trajectories).
#include "epc/dynamics/model.hpp"

namespace epc {

/// Scratch vectors for rk4_step, each of size nx. Allocates on construction only.
struct RungeKuttaWorkspace {
  explicit RungeKuttaWorkspace(int nx);
  Vec k1, k2, k3, k4, tmp;
};

/// Integrates x' = f(x, u) over dt with u held constant (zero-order hold), using `substeps`
/// (values < 1 are treated as 1) equal classical RK4 steps. x (nx) -> x_next (nx); x_next may
/// alias x (in-place stepping). Does not allocate if `work` has size nx (it is resized, which
/// allocates, otherwise).
void rk4_step(const DynamicsModel& model, ConstVecRef x, ConstVecRef u, double dt, int substeps,
              VecRef x_next, RungeKuttaWorkspace& work);

/// Convenience form of rk4_step returning x_next (nx). Allocates.
Vec rk4_step(const DynamicsModel& model, ConstVecRef x, ConstVecRef u, double dt, int substeps = 1);

}  // namespace epc
