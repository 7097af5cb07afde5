#include "epc/flight/epc_controller.hpp"

namespace epc::flight {

EpcController::EpcController(const Database& db, const FeedforwardSwitch& feedforward,
                             const QueryOptions& query)
    : db_(&db), former_(db.data(), feedforward), ws_(db), query_(query) {
  theta_ = MpcParameters::nominal(db.data().problem);
  u_.resize(db.data().problem.nu);
  query_.want_plan = query_.want_plan || former_.wants_plan();
}

ControllerTick EpcController::command(const Vec& x, const ReferenceSource& ref, double t,
                                      VecRef u) noexcept {
  former_.form(x, ref, t, theta_);
  if (adjust_) adjust_->apply(x, theta_);
  last_ = ws_.query(theta_, query_, u_);
  former_.set_plan(last_, ws_);
  former_.to_command(u_);
  if (adjust_) adjust_->applied(u_);
  u = u_;
  ControllerTick tick;
  tick.candidates = last_.candidates_checked;
  switch (last_.status) {
    case QueryStatus::kDatabase:
      tick.outcome = TickOutcome::kOptimal;
      break;
    case QueryStatus::kFallback:
      tick.outcome = TickOutcome::kFallback;
      break;
    case QueryStatus::kLastResort:
      tick.outcome = TickOutcome::kLastResort;
      break;
    default:
      tick.outcome = TickOutcome::kFailed;
      break;
  }
  if (!u_.allFinite()) tick.outcome = TickOutcome::kFailed;
  counters_.count(tick);
  return tick;
}

}  // namespace epc::flight
