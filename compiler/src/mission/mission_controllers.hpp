#pragma once
// The EPC tick as the compiler's replay path flies it (compiler/src/explore/replay.cpp: the
// TickParameters former on a Trajectory, the workspace query, the plan handed back to the
// former, the command mapping), behind the runtime's Controller interface so that the motion
// manager can fly it in place of flight::EpcController. A mission flown with either must fly
// the same ticks to the bit (docs/mission.md).
#include <limits>

#include "epc/compiler/explore/tick_parameters.hpp"
#include "epc/compiler/trajectory.hpp"
#include "epc/flight/controller.hpp"

namespace epc::compiler {

/// The manager's reference as a compiler Trajectory (what TickParameters::form samples).
class ReferenceTrajectory final : public Trajectory {
 public:
  explicit ReferenceTrajectory(const ReferenceSource& ref) : ref_(&ref) {}
  ReferenceSample sample(double t) const override {
    StateReference r;
    ref_->sample(t, r);
    ReferenceSample s;
    s.p = r.p;
    s.v = r.v;
    s.a = r.flat.a;
    s.j = r.flat.j;
    s.s = r.flat.s;
    s.yaw = r.flat.yaw;
    s.yaw_rate = r.flat.yaw_rate;
    s.yaw_acc = r.flat.yaw_acc;
    return s;
  }
  double duration() const override { return std::numeric_limits<double>::infinity(); }

 private:
  const ReferenceSource* ref_;
};

class ReplayPathController final : public flight::Controller {
 public:
  ReplayPathController(const Database& db, const FeedforwardSwitch& feedforward)
      : db_(&db), former_(db.data(), feedforward), ws_(db) {
    theta_ = MpcParameters::nominal(db.data().problem);
    u_.resize(db.data().problem.nu);
    query_.want_plan = former_.wants_plan();
  }
  int state_size() const override { return former_.state_size(); }
  int input_size() const override { return db_->data().problem.nu; }
  double plan_dt() const override { return db_->data().problem.dt; }
  flight::ControllerTick command(const Vec& x, const ReferenceSource& ref, double t,
                                 VecRef u) noexcept override {
    const ReferenceTrajectory traj(ref);
    former_.form(x, traj, t, theta_);
    const QueryResult r = ws_.query(theta_, query_, u_);
    former_.set_plan(r, ws_);
    former_.to_command(u_);
    u = u_;
    flight::ControllerTick tick;
    tick.candidates = r.candidates_checked;
    tick.outcome = r.status == QueryStatus::kDatabase     ? flight::TickOutcome::kOptimal
                   : r.status == QueryStatus::kFallback   ? flight::TickOutcome::kFallback
                   : r.status == QueryStatus::kLastResort ? flight::TickOutcome::kLastResort
                                                          : flight::TickOutcome::kFailed;
    if (!u_.allFinite()) tick.outcome = flight::TickOutcome::kFailed;
    counters_.count(tick);
    return tick;
  }
  void reset() noexcept override { ws_.reset(); }

 private:
  const Database* db_;
  TickParameters former_;
  QueryWorkspace ws_;
  QueryOptions query_;
  MpcParameters theta_;
  Vec u_;
};

}  // namespace epc::compiler
