// `epc simulate`: the exact constrained MPC (the project's QP solver every tick) flown
// along a reference on the translational model, with tracking and solve-time figures.
#include <cstdio>
#include <functional>
#include <memory>
#include <string>

#include "commands.hpp"
#include "epc/compiler/closed_loop.hpp"
#include "epc/compiler/config.hpp"

namespace epc::cli {
namespace {

struct SimulateOptions {
  std::string config;
  std::string trajectory = "circle";
  int steps = 2000;
  int horizon = 0;
  double period = 0.01;
  bool cold = false;
};

SimulateOptions g_sim;

int run_simulate(const SimulateOptions& o) {
  using namespace epc::compiler;
  const ProjectConfig cfg = load_project_config(o.config);
  const MpcProblem p = build_problem(cfg.problem, cfg.vehicle.params, o.horizon);
  const double duration = o.steps * o.period;
  std::unique_ptr<Trajectory> traj;
  Vec x0 = Vec::Zero(6);
  if (o.trajectory == "circle") {
    traj = std::make_unique<CircleTrajectory>(2.0, 2.0, 1.0, duration);
    x0 << 2.0, 0.0, 1.0, 0.0, 0.0, 0.0;
  } else if (o.trajectory == "line") {
    traj = std::make_unique<BackAndForthLine>(Vec3(0, 0, 1), Vec3(4, 0, 0), 1.2, duration);
    x0 << 0.0, 0.0, 1.0, 0.0, 0.0, 0.0;
  } else {
    std::fprintf(stderr, "epc simulate: --trajectory: expected 'circle' or 'line', got '%s'\n",
                 o.trajectory.c_str());
    return 2;
  }
  ClosedLoopOptions opt;
  opt.steps = o.steps;
  opt.control_period = o.period;
  opt.warm_start = !o.cold;
  opt.record_parameters = false;
  const ClosedLoopResult r = run_outer_loop_mpc(p, *traj, x0, opt);
  std::vector<double> iters(r.iterations.begin(), r.iterations.end());
  std::printf("epc simulate: %s, %s model, N = %d, dt = %.3f s, %d rows, %d ticks at %.0f Hz\n",
              o.config.c_str(), cfg.problem.model.c_str(), p.N, p.dt,
              p.state_constraint_count() + p.input_constraint_count(), o.steps, 1.0 / o.period);
  std::printf("  trajectory        %s\n", o.trajectory.c_str());
  std::printf("  QP failures       %d\n", r.failures);
  std::printf("  solve time [us]   median %.2f  p99 %.2f  max %.2f  (%s start)\n",
              quantile(r.solve_us, 0.5), quantile(r.solve_us, 0.99), quantile(r.solve_us, 1.0),
              o.cold ? "cold" : "warm");
  std::printf("  iterations        median %.0f  p99 %.0f  max %.0f\n", quantile(iters, 0.5),
              quantile(iters, 0.99), quantile(iters, 1.0));
  std::printf("  tracking MAE [m]  x %.4f  y %.4f  z %.4f\n", r.tracking_mae(0), r.tracking_mae(1),
              r.tracking_mae(2));
  std::printf("  max |v| [m/s]     x %.4f  y %.4f  z %.4f\n", r.max_abs_velocity(0),
              r.max_abs_velocity(1), r.max_abs_velocity(2));
  std::printf("  max |u| [m/s^2]   x %.4f  y %.4f  z %.4f\n", r.max_abs_command(0),
              r.max_abs_command(1), r.max_abs_command(2));
  return r.failures == 0 ? 0 : 1;
}

}  // namespace

void register_simulate(CLI::App& app) {
  CLI::App* sub = app.add_subcommand(
      "simulate", "Fly the exact outer-loop MPC (QP solved every tick) along a reference");
  sub->add_option("config", g_sim.config, "Top-level config (vehicle + problem)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--trajectory", g_sim.trajectory, "circle (r = 2 m, 2 m/s) or line")
      ->capture_default_str();
  sub->add_option("--steps", g_sim.steps, "Control ticks")->check(CLI::Range(1, 10000000));
  sub->add_option("--horizon", g_sim.horizon, "Override the problem's horizon")
      ->check(CLI::Range(1, 200));
  sub->add_option("--period", g_sim.period, "Control period [s]")->check(CLI::Range(1e-4, 1.0));
  sub->add_flag("--cold", g_sim.cold, "Solve every tick from a cold start");
  sub->callback([] { set_command([] { return run_simulate(g_sim); }); });
}

}  // namespace epc::cli
