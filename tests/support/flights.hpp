#pragma once
// Shared fixtures of the database tests: the default outer-loop database description and
// closed-loop flights under the exact MPC at the 100 Hz control period.
#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"
#include "epc/compiler/explore/exploration.hpp"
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

/// A small exploration set: circles and back-and-forth lines of growing size and speed,
/// 4 s each, a pure function of the index.
inline compiler::TrajectorySource small_source(int count) {
  compiler::TrajectorySource s;
  s.count = count;
  s.make = [](int i) -> std::unique_ptr<compiler::Trajectory> {
    if (i % 2 == 0)
      return std::make_unique<compiler::CircleTrajectory>(0.8 + 0.35 * i, 0.8 + 0.3 * i, 1.0, 4.0);
    return std::make_unique<compiler::BackAndForthLine>(
        Vec3(0, 0, 1), Vec3(1.0 + 0.4 * i, 0.5 * i, 0.2), 1.0 + 0.1 * i, 4.0);
  };
  s.describe = [](int i) { return "item " + std::to_string(i); };
  return s;
}

}  // namespace epc::test
