#pragma once
// The QP parameters of one control tick from the state estimate and a reference trajectory,
// for each model a database can be built for: the outer loop (outer_loop_parameters, eq.
// 2.25-2.27) and the full-state model (FullStateParameters: yaw-aligned frame, residual in
// c~). Exploration, evaluation, replay and the experiments form parameters through this one
// class, so what is explored is what is flown.
#include <cmath>
#include <string>
#include <vector>

#include "epc/compiler/trajectory.hpp"
#include "epc/control/full_state_parameters.hpp"
#include "epc/db/database_data.hpp"
#include "epc/db/query.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc::compiler {

/// The flat output of a reference sample (acceleration, jerk, snap, yaw derivatives).
FlatOutput flat_output(const ReferenceSample& s);

class TickParameters {
 public:
  /// Throws std::invalid_argument for a model other than "outer_loop" or "full_state".
  /// Keeps a reference to data.problem: `data` must outlive this object. Allocates.
  TickParameters(const DatabaseData& data, const FeedforwardSwitch& feedforward);

  /// State size of the model: 6 or 12.
  int state_size() const { return state_size_; }
  /// Writes `out` (sizes of MpcParameters::nominal) for the estimate x (state_size()) at time
  /// t along `traj`: every parameter, the nominal input bounds included, so that whatever a
  /// tick changed in `out` (robust tightening) does not carry over to the next. Allocates nothing
  /// for the full-state model; the outer loop's outer_loop_parameters does not either.
  void form(const Vec& x, const Trajectory& traj, double t, MpcParameters& out);
  /// The MPC's first input (nu) -> the plant's command, for the state of the last form():
  /// the full-state model's vertical thrust becomes the thrust along z_B
  /// (FullStateParameters::to_wrench); the outer loop's acceleration is the command itself.
  /// Does not allocate.
  /// The full-state residual is evaluated at this input's thrust on the next tick
  /// (FullStateParameters::set_operating_thrust).
  void to_command(VecRef u) {
    if (!full_state_) return;
    if (std::isfinite(u(0))) full_.set_operating_thrust(u(0));
    full_.to_wrench(u);
  }
  /// The operating thrust the next form() uses (full-state model; unused otherwise).
  double operating_thrust() const { return full_.operating_thrust(); }
  void set_operating_thrust(double vertical_thrust) { full_.set_operating_thrust(vertical_thrust); }
  /// The whole plan (N nu, the QP's inputs, before to_command) of the parameters of the last
  /// form(), or clear_plan() when the tick had none (a fallback, a failed solve): the next
  /// form() takes the full-state residual along its predicted path
  /// (FullStateParameters::set_plan), the plan's age being the time between the two forms.
  /// Unused for the outer loop. Does not allocate.
  void set_plan(ConstVecRef plan) {
    if (!wants_plan() || plan.size() != plan_.size()) return clear_plan();
    plan_ = plan;
    has_plan_ = true;
  }
  void clear_plan() { has_plan_ = false; }
  /// After a database query: the whole plan of a hit (every block from the database), none
  /// otherwise. The query must have had want_plan when wants_plan().
  void set_plan(const QueryResult& r, const QueryWorkspace& ws) {
    if (r.status == QueryStatus::kDatabase)
      set_plan(ws.plan());
    else
      clear_plan();
  }
  /// True when the parameters use whole plans (full-state model, state feedforward along the
  /// plan): callers then ask the database for them.
  bool wants_plan() const { return full_state_ && feedforward_.state && feedforward_.along_plan; }

 private:
  const DatabaseData* data_;
  FeedforwardSwitch feedforward_;
  bool full_state_ = false;
  int state_size_ = 6;
  FullStateParameters full_;
  std::vector<StateReference> refs_;
  Vec gu_;    // the outer loop's nominal input bounds, written every tick
  Vec plan_;  // the last set_plan (N nu)
  bool has_plan_ = false;
  double t_form_ = 0.0;  // the time of the last form()
};

}  // namespace epc::compiler
