#include "epc/flight/mpc_controller.hpp"

#include <stdexcept>

#include "epc/db/builder.hpp"

namespace epc::flight {

MpcController::MpcController(DatabaseData data, const FeedforwardSwitch& feedforward)
    : data_(std::move(data)), former_(data_, feedforward) {
  data_.tables.clear();
  mpc_ = std::make_unique<CondensedMpc>(data_.problem);
  solver_ = std::make_unique<DualActiveSetQp>(mpc_->n(), mpc_->m());
  if (!solver_->setup(mpc_->H(), mpc_->Gamma()))
    throw std::invalid_argument("MPC: the condensed QP of the problem is not convex");
  // The fallback of a database without controllers: every query is a miss.
  DatabaseData empty = data_;
  {
    DatabaseBuilder b(empty);
    empty = b.finish();
  }
  std::string error;
  empty_ = Database::create(std::move(empty), &error);
  if (!empty_) throw std::invalid_argument("MPC: " + error);
  fallback_ = std::make_unique<QueryWorkspace>(*empty_);
  theta_ = MpcParameters::nominal(data_.problem);
  h_.resize(mpc_->n());
  gamma_.resize(mpc_->m());
  u_.resize(data_.problem.nu);
  warm_.reserve(static_cast<std::size_t>(mpc_->m()));
}

ControllerTick MpcController::command(const Vec& x, const ReferenceSource& ref, double t,
                                      VecRef u) noexcept {
  former_.form(x, ref, t, theta_);
  if (adjust_) adjust_->apply(x, theta_);
  const ControllerTick tick = solve_formed(u);
  if (adjust_) adjust_->applied(u);
  return tick;
}

ControllerTick MpcController::solve_formed(VecRef u) noexcept {
  mpc_->linear_term(theta_, h_);
  mpc_->bounds(theta_, gamma_);
  const QpStatus st =
      solver_->solve(h_, gamma_, IndexSpan{warm_.data(), static_cast<int>(warm_.size())});
  ControllerTick tick;
  solved_ = st == QpStatus::kOptimal;
  if (solved_) {
    const Vec& plan = solver_->solution();
    former_.set_plan(plan);
    const IndexSpan a = solver_->active_set();
    warm_.assign(a.begin(), a.end());
    u = plan.head(data_.problem.nu);
    tick.outcome = TickOutcome::kOptimal;
  } else {
    warm_.clear();
    former_.clear_plan();
    const QueryResult r = fallback_->query(theta_, QueryOptions{}, u_);
    u = u_;
    tick.outcome = r.status == QueryStatus::kRejectedInput ? TickOutcome::kFailed
                   : r.status == QueryStatus::kLastResort  ? TickOutcome::kLastResort
                                                           : TickOutcome::kFallback;
  }
  former_.to_command(u);
  if (!u.allFinite()) tick.outcome = TickOutcome::kFailed;
  counters_.count(tick);
  return tick;
}

void MpcController::reset() noexcept {
  warm_.clear();
  solved_ = false;
  former_.reset();
}

}  // namespace epc::flight
