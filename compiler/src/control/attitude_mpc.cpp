#include "epc/compiler/control/attitude_mpc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "epc/compiler/control/fallback_database.hpp"

namespace epc::compiler {
namespace {

const DatabaseData& checked_base(const DatabaseData& base) {
  if (base.model != "inner_loop")
    throw std::invalid_argument(
        "AttitudeMpcController: expected a problem of model inner_loop, "
        "got '" +
        base.model + "'");
  return base;
}

}  // namespace

AttitudeMpcController::AttitudeMpcController(const DatabaseData& base,
                                             const AttitudeMpcOptions& options)
    : mode_(Mode::kExact), options_(options), base_(checked_base(base)) {
  base_.tables.clear();
  if (options.record_capacity < 0)
    throw std::invalid_argument("AttitudeMpcController: record_capacity must be >= 0");
  init_common(options);
  mpc_ = std::make_unique<CondensedMpc>(base_.problem);
  solver_ = std::make_unique<DualActiveSetQp>(mpc_->n(), mpc_->m(), options.qp);
  if (!solver_->setup(mpc_->H(), mpc_->Gamma()))
    throw std::invalid_argument("AttitudeMpcController: the condensed QP is not convex");
  // As the outer loop's exploration: the fallback of a failed tick is the runtime's soft QP of
  // a database without controllers.
  builder_ = std::make_unique<DatabaseBuilder>(base_);
  empty_db_ = fallback_database(base_, "AttitudeMpcController");
  workspace_ = std::make_unique<QueryWorkspace>(*empty_db_);
  h_ = Vec::Zero(mpc_->n());
  gamma_ = Vec::Zero(mpc_->m());
  warm_.assign(static_cast<std::size_t>(mpc_->n()), 0);

  const int cap = options.record ? options.record_capacity : 0;
  const MpcProblem& p = base_.problem;
  log_r_ = Mat::Zero(p.N * p.nx, cap);
  log_c_ = Mat::Zero(p.nx, cap);
  log_uref_ = Mat::Zero(p.N * p.nu, cap);
  log_gx_ = Mat::Zero(p.state_constraint_count(), cap);
  log_gu_ = Mat::Zero(p.input_constraint_count(), cap);
  log_active_.assign(static_cast<std::size_t>(cap) * static_cast<std::size_t>(mpc_->n()), 0);
  log_active_size_.assign(static_cast<std::size_t>(cap), 0);
  log_chain_start_.assign(static_cast<std::size_t>(cap), 0);
}

AttitudeMpcController::AttitudeMpcController(std::shared_ptr<const Database> database,
                                             const AttitudeMpcOptions& options)
    : mode_(Mode::kDatabase), options_(options), db_(std::move(database)) {
  if (!db_) throw std::invalid_argument("AttitudeMpcController: no database");
  checked_base(db_->data());
  init_common(options);
  workspace_ = std::make_unique<QueryWorkspace>(*db_);
}

void AttitudeMpcController::init_common(const AttitudeMpcOptions& options) {
  const DatabaseData& d = data();
  former_ = std::make_unique<AttitudeParameters>(d.problem, d.vehicle, options.parameters);
  if (!former_->valid())
    throw std::invalid_argument(std::string("AttitudeMpcController: ") + former_->error());
  params_ = MpcParameters::nominal(d.problem);
  u_ = Vec::Zero(d.problem.nu);
  sigma0_ = Mat::Zero(d.problem.nx, d.problem.nx);
  tick_us_.reserve(static_cast<std::size_t>(std::max(0, options.timing_capacity)));
  if (options.robust)
    robust_ = std::make_unique<RobustTightening>(d.problem, options.robust_config);
}

void AttitudeMpcController::reset(double /*inner_period*/) {
  warm_size_ = 0;
  chain_ = false;
  workspace_->reset();
}

Vec3 AttitudeMpcController::torque(ConstVecRef state, const AttitudeReference& reference) {
  if (tick_us_.size() < tick_us_.capacity()) {
    const auto t0 = std::chrono::steady_clock::now();
    const Vec3 tau = compute_torque(state, reference);
    tick_us_.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    return tau;
  }
  return compute_torque(state, reference);
}

Vec3 AttitudeMpcController::compute_torque(ConstVecRef state, const AttitudeReference& reference) {
  ++counters_.ticks;
  const MpcProblem& p = problem();
  const bool use_horizon = reference.horizon != nullptr && reference.horizon_size > 1 &&
                           std::abs(reference.horizon_dt - p.dt) <= 1e-9 * p.dt;
  const AttitudeTarget* targets = reference.horizon;
  int count = reference.horizon_size;
  if (!use_horizon) {
    held_ = reference.current();
    targets = &held_;
    count = 1;
  }
  bool finite = true;
  for (int j = 0; j < count && finite; ++j)
    finite = targets[j].attitude.allFinite() && targets[j].body_rates.allFinite() &&
             targets[j].torque.allFinite();
  if (!finite || !former_->form(state, targets, count, params_)) {
    // Nothing sensible to track: no torque. The Markov state and warm start stay.
    ++counters_.rejected;
    return Vec3::Zero();
  }
  if (robust_) {
    counters_.clamped_boxes += robust_->tighten(sigma0_, params_);
    // Rows of the first predicted step: margins of wx, wy (inner state 3, 4).
    const double m = robust_->state_margins().col(1).segment<2>(3).maxCoeff();
    counters_.max_rate_margin = std::max(counters_.max_rate_margin, m);
    counters_.rate_margin_sum += m;
  }
  return mode_ == Mode::kExact ? exact_torque() : database_torque();
}

void AttitudeMpcController::set_estimate_std(ConstVecRef std) {
  if (robust_) sigma0_.diagonal() = std.tail<6>().array().square().matrix();
}

Vec3 AttitudeMpcController::exact_torque() {
  mpc_->linear_term(params_, h_);
  mpc_->bounds(params_, gamma_);
  last_status_ = solver_->solve(h_, gamma_, IndexSpan{warm_.data(), warm_size_});
  counters_.qp_iterations += solver_->iterations();
  if (last_status_ == QpStatus::kOptimal) {
    u_ = solver_->solution().head(problem().nu);
    const IndexSpan a = solver_->active_set();
    for (int i = 0; i < a.size; ++i) warm_[static_cast<std::size_t>(i)] = a[i];
    warm_size_ = a.size;
    if (options_.record) log_tick(a);
  } else {
    // Not flyable by the exact MPC (e.g. a state outside the rate bounds that the torques
    // cannot bring back in one step): the runtime's soft-constrained fallback flies this tick
    // and the chain of controllers breaks (explore/flight.cpp).
    ++counters_.qp_failures;
    warm_size_ = 0;
    chain_ = false;
    last_query_ = workspace_->query(params_, options_.query, u_);
  }
  return u_.head<3>();
}

void AttitudeMpcController::log_tick(IndexSpan active) {
  if (log_count_ >= static_cast<int>(log_chain_start_.size())) {
    // Full: fly on, but the recorded chain must not jump over the unrecorded ticks.
    ++counters_.dropped_ticks;
    chain_ = false;
    return;
  }
  const Index i = log_count_;
  log_r_.col(i) = params_.r;
  log_c_.col(i) = params_.c;
  log_uref_.col(i) = params_.uref;
  log_gx_.col(i) = params_.gx;
  log_gu_.col(i) = params_.gu;
  const std::size_t n = static_cast<std::size_t>(mpc_->n());
  for (int k = 0; k < active.size; ++k)
    log_active_[static_cast<std::size_t>(i) * n + static_cast<std::size_t>(k)] = active[k];
  log_active_size_[static_cast<std::size_t>(i)] = active.size;
  log_chain_start_[static_cast<std::size_t>(i)] = chain_ ? 0 : 1;
  chain_ = true;
  ++log_count_;
  ++counters_.recorded_ticks;
}

Vec3 AttitudeMpcController::database_torque() {
  last_query_ = workspace_->query(params_, options_.query, u_);
  counters_.candidates += last_query_.candidates_checked;
  if (last_query_.status == QueryStatus::kDatabase)
    ++counters_.hits;
  else if (last_query_.status == QueryStatus::kRejectedInput)
    ++counters_.rejected;
  else
    ++counters_.fallbacks;
  return u_.head<3>();
}

void AttitudeMpcController::flush_experience() {
  if (mode_ != Mode::kExact || log_count_ == 0) return;
  MpcParameters p = MpcParameters::nominal(base_.problem);
  const std::size_t n = static_cast<std::size_t>(mpc_->n());
  for (int i = 0; i < log_count_; ++i) {
    const std::size_t si = static_cast<std::size_t>(i);
    p.r = log_r_.col(i);
    p.c = log_c_.col(i);
    p.uref = log_uref_.col(i);
    p.gx = log_gx_.col(i);
    p.gu = log_gu_.col(i);
    if (log_chain_start_[si]) builder_->break_chain();
    builder_->observe(p, IndexSpan{log_active_.data() + si * n, log_active_size_[si]});
  }
  log_count_ = 0;
}

DatabaseData AttitudeMpcController::experience() {
  if (mode_ != Mode::kExact) return db_->data();
  flush_experience();
  return builder_->finish();
}

}  // namespace epc::compiler
