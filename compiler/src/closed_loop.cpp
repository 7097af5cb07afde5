#include "epc/compiler/closed_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "epc/control/outer_loop_parameters.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc::compiler {

void outer_loop_parameters(const MpcProblem& p, const Vec& x, const Trajectory& traj, double t,
                           MpcParameters& out) {
  epc::outer_loop_parameters(
      p, x, t,
      [&traj](double when) {
        const ReferenceSample s = traj.sample(when);
        TranslationalReference r;
        r.p = s.p;
        r.v = s.v;
        r.a = s.a;
        return r;
      },
      true, out);
}

ClosedLoopResult run_outer_loop_mpc(const MpcProblem& p, const Trajectory& traj, const Vec& x_init,
                                    const ClosedLoopOptions& options) {
  const CondensedMpc mpc(p);
  DualActiveSetQp solver(mpc.n(), mpc.m());
  ClosedLoopResult res;
  if (!solver.setup(mpc.H(), mpc.Gamma())) {
    res.failures = options.steps;
    return res;
  }
  const double period = options.control_period > 0 ? options.control_period : p.dt;
  const OuterLoopModel model;
  const DiscreteAffineModel plant = discretize(model, Vec::Zero(6), Vec::Zero(3), period);

  MpcParameters th = MpcParameters::nominal(p);
  Vec h(mpc.n()), gamma(mpc.m()), x = x_init, u(3);
  std::vector<int> warm;
  for (int step = 0; step < options.steps; ++step) {
    const double t = step * period;
    outer_loop_parameters(p, x, traj, t, th);
    mpc.linear_term(th, h);
    mpc.bounds(th, gamma);
    const IndexSpan ws{warm.data(), static_cast<int>(warm.size())};
    const auto t0 = std::chrono::steady_clock::now();
    const QpStatus st = solver.solve(h, gamma, options.warm_start ? ws : IndexSpan{});
    const auto t1 = std::chrono::steady_clock::now();
    res.solve_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    res.iterations.push_back(solver.iterations());
    if (st == QpStatus::kOptimal) {
      u = solver.solution().head(3);
      const IndexSpan a = solver.active_set();
      warm.assign(a.begin(), a.end());
    } else {
      ++res.failures;
      u.setZero();
      warm.clear();
    }
    if (options.record_parameters) res.parameters.push_back(th);
    res.active_sets.push_back(warm);
    res.states.push_back(x);
    res.commands.push_back(u);
    const ReferenceSample ref = traj.sample(t);
    for (int i = 0; i < 3; ++i) {
      res.max_abs_velocity(i) = std::max(res.max_abs_velocity(i), std::abs(x(3 + i)));
      res.max_abs_command(i) = std::max(res.max_abs_command(i), std::abs(u(i)));
      res.tracking_mae(i) += std::abs(x(i) - ref.p(i));
    }
    x = plant.A * x + plant.B * u;
  }
  if (options.steps > 0) res.tracking_mae /= options.steps;
  return res;
}

double quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double pos = q * static_cast<double>(values.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  const std::size_t j = std::min(values.size() - 1, i + 1);
  return values[i] + (pos - static_cast<double>(i)) * (values[j] - values[i]);
}

}  // namespace epc::compiler
