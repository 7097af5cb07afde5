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

/// Two training flights under the exact MPC: a circle at height 1 m from rest on it at
/// (radius, 0, 1), and a back-and-forth line along +x from rest at (0, 0, 1), each `steps` ticks.
struct CircleAndLine {
  int N = 10;                                    ///< the horizon of base_data()
  double radius = 2.0, speed = 2.0;              ///< the circle's (CircleTrajectory)
  double line_length = 4.0, segment_time = 1.5;  ///< the line's (BackAndForthLine)
  double duration = 20.0;                        ///< of both trajectories, s
  int steps = 1500;
};

/// The database the two flights of `f` train (every tick's active set observed, a chain break
/// between the flights), unnamed. Allocates.
inline DatabaseData circle_and_line_database(const CircleAndLine& f = {}) {
  DatabaseBuilder builder(base_data(f.N));
  const MpcProblem p = builder.finish().problem;
  const compiler::CircleTrajectory circle(f.radius, f.speed, 1.0, f.duration);
  const compiler::BackAndForthLine line(Vec3(0, 0, 1), Vec3(f.line_length, 0, 0), f.segment_time,
                                        f.duration);
  for (const auto& run :
       {fly(p, circle, start(f.radius, 0, 1), f.steps), fly(p, line, start(0, 0, 1), f.steps)}) {
    builder.break_chain();
    for (std::size_t k = 0; k < run.parameters.size(); ++k) {
      const auto& a = run.active_sets[k];
      builder.observe(run.parameters[k], IndexSpan{a.data(), static_cast<int>(a.size())});
    }
  }
  return builder.finish();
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
