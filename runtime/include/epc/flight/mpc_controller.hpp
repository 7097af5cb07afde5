#pragma once
// The plain linear MPC (report chapter 5's baseline, section 2.5): the condensed QP of the
// problem (eq. 2.28-2.30) solved exactly every tick by the dual active-set solver, warm-started
// from the last tick's active set. When the QP is not solved (infeasible, iteration limit) the
// problem's fallback answers: the soft-constrained QP over the fallback horizon (eq.
// 2.36-2.37) or its clipped last resort, the same fallback a database miss gets.
#include <memory>
#include <string>
#include <vector>

#include "epc/control/tick_former.hpp"
#include "epc/db/database.hpp"
#include "epc/db/query.hpp"
#include "epc/flight/controller.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc::flight {

class MpcController final : public Controller {
 public:
  /// The MPC of `data` (problem, model, vehicle, fallback; its tables are dropped). Throws
  /// std::invalid_argument for a model other than outer_loop / full_state or a QP that is not
  /// convex. Allocates.
  MpcController(DatabaseData data, const FeedforwardSwitch& feedforward);

  int state_size() const override { return former_.state_size(); }
  int input_size() const override { return data_.problem.nu; }
  double plan_dt() const override { return data_.problem.dt; }
  ControllerTick command(const Vec& x, const ReferenceSource& ref, double t,
                         VecRef u) noexcept override;
  const Vec* last_plan() const noexcept override {
    return solved_ ? &solver_->solution() : nullptr;
  }
  void reset() noexcept override;

  /// The two halves of command() without the adjustment, for a caller that sets parameters of
  /// its own between them (the exact MPC of another controller's adjusted QP): form() writes
  /// parameters() from the estimate and the reference; solve_formed() solves them.
  void form(const Vec& x, const ReferenceSource& ref, double t) noexcept {
    former_.form(x, ref, t, theta_);
  }
  MpcParameters& parameters() { return theta_; }
  const MpcParameters& parameters() const { return theta_; }
  ControllerTick solve_formed(VecRef u) noexcept;

  const DatabaseData& data() const { return data_; }
  TickFormer& former() { return former_; }
  /// The optimal active set of the last solved QP (rows of the condensed Gamma).
  IndexSpan active_set() const { return solver_->active_set(); }

 private:
  DatabaseData data_;
  TickFormer former_;
  std::unique_ptr<CondensedMpc> mpc_;
  std::unique_ptr<DualActiveSetQp> solver_;
  std::unique_ptr<Database> empty_;  // no controllers: its query is the fallback
  std::unique_ptr<QueryWorkspace> fallback_;
  MpcParameters theta_;
  Vec h_, gamma_, u_;
  std::vector<int> warm_;  // capacity m: assign() never reallocates
  bool solved_ = false;
};

}  // namespace epc::flight
