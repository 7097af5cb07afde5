#pragma once
// The QP parameters of one control tick from the state estimate and a reference trajectory,
// for each model a database can be built for: the runtime's TickFormer (the outer loop's
// outer_loop_parameters, eq. 2.25-2.27, and the full-state model's FullStateParameters) on a
// sampled Trajectory. Exploration, evaluation, replay and the experiments form parameters
// through this one class, and the onboard controllers through the same TickFormer, so what is
// explored is what is flown.
#include "epc/compiler/trajectory.hpp"
#include "epc/control/reference_source.hpp"
#include "epc/control/tick_former.hpp"
#include "epc/db/database_data.hpp"
#include "epc/db/query.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc::compiler {

/// The flat output of a reference sample (acceleration, jerk, snap, yaw derivatives).
FlatOutput flat_output(const ReferenceSample& s);

/// A Trajectory as the runtime's reference source (p, v and the flat output of each sample).
/// Keeps a reference to `traj`.
class TrajectoryReference final : public ReferenceSource {
 public:
  explicit TrajectoryReference(const Trajectory& traj) : traj_(&traj) {}
  void sample(double t, StateReference& out) const override {
    const ReferenceSample s = traj_->sample(t);
    out.p = s.p;
    out.v = s.v;
    out.flat = flat_output(s);
  }

 private:
  const Trajectory* traj_;
};

class TickParameters {
 public:
  /// Throws std::invalid_argument for a model other than "outer_loop" or "full_state".
  /// Keeps a reference to data.problem: `data` must outlive this object. Allocates.
  TickParameters(const DatabaseData& data, const FeedforwardSwitch& feedforward)
      : former_(data, feedforward) {}

  /// State size of the model: 6 or 12.
  int state_size() const { return former_.state_size(); }
  /// Writes `out` (sizes of MpcParameters::nominal) for the estimate x (state_size()) at time
  /// t along `traj` (TickFormer::form). Allocates nothing.
  void form(const Vec& x, const Trajectory& traj, double t, MpcParameters& out) {
    former_.form(x, TrajectoryReference(traj), t, out);
  }
  /// TickFormer::to_command: the MPC's first input -> the plant's command.
  void to_command(VecRef u) { former_.to_command(u); }
  double operating_thrust() const { return former_.operating_thrust(); }
  void set_operating_thrust(double vertical_thrust) {
    former_.set_operating_thrust(vertical_thrust);
  }
  /// TickFormer::set_plan / clear_plan: the last tick's plan for the full-state residual.
  void set_plan(ConstVecRef plan) { former_.set_plan(plan); }
  void clear_plan() { former_.clear_plan(); }
  void set_plan(const QueryResult& r, const QueryWorkspace& ws) { former_.set_plan(r, ws); }
  bool wants_plan() const { return former_.wants_plan(); }
  TickFormer& former() { return former_; }

 private:
  TickFormer former_;
};

}  // namespace epc::compiler
