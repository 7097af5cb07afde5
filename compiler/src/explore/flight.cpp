#include "epc/compiler/explore/flight.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "epc/compiler/closed_loop.hpp"
#include "epc/db/builder.hpp"

namespace epc::compiler {

void initial_state(const Trajectory& traj, const FlightOptions& options, std::uint64_t stream,
                   Vec3& p, Vec3& v) {
  if (options.has_start) {
    p = options.start_position;
    v = options.start_velocity;
  } else {
    p = traj.sample(0.0).p;
    v.setZero();
  }
  std::uint64_t s = stream;
  for (int i = 0; i < 3; ++i) p(i) += options.initial_position_offset * (2 * uniform01(s) - 1);
  for (int i = 0; i < 3; ++i) v(i) += options.initial_velocity_offset * (2 * uniform01(s) - 1);
}

KickSchedule::KickSchedule(const FlightOptions& options, std::uint64_t stream)
    : interval_(options.kick_interval),
      position_(options.kick_position),
      velocity_(options.kick_velocity),
      // A stream apart from the start offsets' (which draw from `stream` itself).
      state_(mix_stream(stream, 0x6b69636bull)),
      next_(std::numeric_limits<double>::infinity()) {
  if (interval_ > 0) next_ = -interval_ * std::log1p(-uniform01(state_));
}

bool KickSchedule::due(double t, Vec3& dp, Vec3& dv) {
  if (t < next_) return false;
  for (int i = 0; i < 3; ++i) dp(i) = position_ * (2 * uniform01(state_) - 1);
  for (int i = 0; i < 3; ++i) dv(i) = velocity_ * (2 * uniform01(state_) - 1);
  next_ = t - interval_ * std::log1p(-uniform01(state_));
  return true;
}

long flight_ticks(const Trajectory& traj, const FlightOptions& options, double period) {
  double T = traj.duration() + options.settle_time;
  if (options.max_duration > 0) T = std::min(T, options.max_duration);
  return std::max(1L, static_cast<long>(std::floor(T / period + 1e-9)));
}

ExperienceFlier::ExperienceFlier(const DatabaseData& base)
    : base_(base),
      mpc_(std::make_unique<CondensedMpc>(base.problem)),
      solver_(mpc_->n(), mpc_->m()) {
  if (base_.model != "outer_loop" && base_.model != "full_state")
    throw std::invalid_argument(
        "exploration flies the outer_loop or full_state model; problem model is '" + base_.model +
        "'");
  base_.tables.clear();
  if (!solver_.setup(mpc_->H(), mpc_->Gamma()))
    throw std::invalid_argument("exploration: the condensed QP of the problem is not convex");
  empty_db_ = fallback_database(base_, "exploration");
}

FlightExperience ExperienceFlier::fly(const Trajectory& traj, Plant& plant,
                                      const FlightOptions& options, std::uint64_t stream,
                                      const std::atomic<bool>* cancel) {
  const MpcProblem& p = base_.problem;
  TickParameters former(base_, options.feedforward);
  if (plant.state_size() != former.state_size() || plant.input_size() != p.nu)
    throw std::invalid_argument("exploration: the plant does not fly the " + base_.model +
                                " model");
  DatabaseBuilder builder(base_);
  FlightExperience out;
  const BlockStructure& blocks = builder.blocks();
  out.first_tick.assign(blocks.tables.size(), {});

  QueryWorkspace fallback(*empty_db_);
  QueryOptions qopt;
  MpcParameters th = MpcParameters::nominal(p);
  const int nx = plant.state_size();
  Vec h(mpc_->n()), gamma(mpc_->m()), x(nx), truth(nx), u(p.nu), plan(mpc_->n());
  std::vector<int> warm, oriented;
  Vec3 p0, v0;
  initial_state(traj, options, stream, p0, v0);
  plant.reset(p0, v0, traj.sample(0.0).yaw);
  const double period = plant.period();
  const long ticks = flight_ticks(traj, options, period);
  bool chain = false;
  KickSchedule kicks(options, stream);
  Vec3 dp, dv;
  long k = 0;
  for (; k < ticks; ++k) {
    // A signal stops a long flight between ticks, not after it (the flight is discarded).
    if (cancel && cancel->load(std::memory_order_relaxed)) break;
    const double t = static_cast<double>(k) * period;
    if (kicks.due(t, dp, dv)) plant.kick(dp, dv);
    plant.estimate(x);
    former.form(x, traj, t, th);
    mpc_->linear_term(th, h);
    mpc_->bounds(th, gamma);
    const QpStatus st =
        solver_.solve(h, gamma, IndexSpan{warm.data(), static_cast<int>(warm.size())});
    out.qp_iterations += solver_.iterations();
    int plan_size = p.nu;
    if (st == QpStatus::kOptimal) {
      plan = solver_.solution();
      plan_size = mpc_->n();
      former.set_plan(plan);
      const IndexSpan a = solver_.active_set();
      warm.assign(a.begin(), a.end());
      if (!chain) builder.break_chain();
      chain = true;
      builder.observe(th, a, &oriented);
      for (std::size_t b = 0; b < oriented.size(); ++b) {
        const int o = oriented[b];
        if (o < 0) continue;
        const int tb = blocks.blocks[b].table;
        const bool sym = !blocks.tables[static_cast<std::size_t>(tb)].mirror.empty();
        const std::size_t e = static_cast<std::size_t>(sym ? o / 2 : o);
        auto& ft = out.first_tick[static_cast<std::size_t>(tb)];
        if (e >= ft.size()) ft.resize(e + 1, static_cast<int>(k));
      }
    } else {
      // Not flyable by the exact MPC (e.g. a start outside the state bounds): the runtime's
      // soft-constrained fallback flies this tick and the chain of controllers breaks.
      ++out.qp_failures;
      out.failure_ticks.push_back(static_cast<int>(k));
      warm.clear();
      chain = false;
      former.clear_plan();
      fallback.query(th, qopt, u);
      plan.head(p.nu) = u;
    }
    former.to_command(plan.head(p.nu));
    const ReferenceSample ref = traj.sample(t);
    plant.truth(truth);
    out.tracking_sq_sum += (truth.head<3>() - ref.p).squaredNorm();
    out.max_abs_velocity = out.max_abs_velocity.cwiseMax(truth.segment<3>(3).cwiseAbs());
    plant.apply(PlantCommand{plan.head(plan_size), p.dt, &ref});
  }
  out.ticks = k;
  out.saturated_steps = plant.saturated_steps();
  out.content = builder.finish();
  return out;
}

}  // namespace epc::compiler
