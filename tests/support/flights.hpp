#pragma once
// Shared fixtures of the database tests: the default outer-loop database description and
// closed-loop flights under the exact MPC at the 100 Hz control period.
#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/db/builder.hpp"

namespace epc::test {

/// The default config's empty database description with horizon N.
inline DatabaseData base_data(int N = 10) {
  const auto cfg = compiler::load_project_config(EPC_SOURCE_DIR "/datasets/configs/default.yaml");
  return compiler::database_data(cfg.vehicle, cfg.problem, N);
}

/// A state at rest at (x, y, z).
inline Vec start(double x, double y, double z) {
  Vec s = Vec::Zero(6);
  s << x, y, z, 0, 0, 0;
  return s;
}

/// `steps` ticks of 0.01 s along `traj` from x0 under the exact MPC of p.
inline compiler::ClosedLoopResult fly(const MpcProblem& p, const compiler::Trajectory& traj,
                                      const Vec& x0, int steps) {
  compiler::ClosedLoopOptions opt;
  opt.steps = steps;
  opt.control_period = 0.01;
  return compiler::run_outer_loop_mpc(p, traj, x0, opt);
}

}  // namespace epc::test
