#pragma once
// Experience-driven predictive control onboard (report sections 2.5-2.6, 3.3.1): a compiled
// database queried every tick, in the Markov order of Alg. 4 (or the importance order of the
// report's regular EPC), with the database's own fallback on a miss (an exact solve within
// the budget, the soft-constrained QP, the clipped last resort). Robust tightening and
// learned models enter as a ParameterAdjustment before the query.
#include "epc/control/tick_former.hpp"
#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/flight/controller.hpp"

namespace epc::flight {

class EpcController final : public Controller {
 public:
  /// Queries `db` (not owned: it must outlive this controller). Throws std::invalid_argument
  /// for a model other than outer_loop / full_state. Allocates.
  EpcController(const Database& db, const FeedforwardSwitch& feedforward,
                const QueryOptions& query = QueryOptions{});

  int state_size() const override { return former_.state_size(); }
  int input_size() const override { return db_->data().problem.nu; }
  double plan_dt() const override { return db_->data().problem.dt; }
  ControllerTick command(const Vec& x, const ReferenceSource& ref, double t,
                         VecRef u) noexcept override;
  /// A hit's whole plan when the query asked for it (QueryOptions::want_plan).
  const Vec* last_plan() const noexcept override {
    return query_.want_plan && last_.status == QueryStatus::kDatabase ? &ws_.plan() : nullptr;
  }
  void reset() noexcept override {
    former_.reset();
    ws_.reset();
  }

  /// Query order (Markov by default; kImportanceScan: the report's regular EPC) and the other
  /// query options. want_plan is kept on when the former needs plans (full-state residual
  /// along the plan).
  void set_order(QueryOrder order) { query_.order = order; }
  void set_want_plan(bool want) { query_.want_plan = want || former_.wants_plan(); }
  const QueryOptions& query_options() const { return query_; }

  const Database& database() const { return *db_; }
  const QueryWorkspace& workspace() const { return ws_; }
  TickFormer& former() { return former_; }
  /// The parameters and the query result of the last command().
  const MpcParameters& parameters() const { return theta_; }
  const QueryResult& last_query() const { return last_; }

 private:
  const Database* db_;
  TickFormer former_;
  QueryWorkspace ws_;
  QueryOptions query_;
  MpcParameters theta_;
  QueryResult last_;
  Vec u_;
};

}  // namespace epc::flight
