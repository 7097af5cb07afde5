#pragma once
// The QP parameters of one control tick from the state estimate and a reference, for each
// model a database can be built for (report eq. 2.25-2.30 and section 2.6.1):
//   - outer_loop: outer_loop_parameters (x = [p v], deviation coordinates, input the
//     gravity-compensated acceleration) with the problem's nominal input bounds;
//   - full_state: FullStateParameters (yaw-aligned frame, residual in c~, optionally along the
//     last tick's plan).
// One implementation for everything that flies a database: the onboard controllers
// (epc/flight/*_controller.hpp) and the compiler's exploration, replay and experiments, so
// that what is explored is what is flown.
#include <cmath>
#include <vector>

#include "epc/control/full_state_parameters.hpp"
#include "epc/control/reference_source.hpp"
#include "epc/db/database_data.hpp"
#include "epc/db/query.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc {

class TickFormer {
 public:
  /// Throws std::invalid_argument for a model other than "outer_loop" or "full_state" or a
  /// full-state problem that is not 12 x 4. Keeps a reference to data.problem: `data` must
  /// outlive this object. Allocates.
  TickFormer(const DatabaseData& data, const FeedforwardSwitch& feedforward);

  /// State size of the model: 6 or 12.
  int state_size() const { return state_size_; }
  bool full_state() const { return full_state_; }
  const FeedforwardSwitch& feedforward() const { return feedforward_; }

  /// Writes every parameter of `out` (sizes of MpcParameters::nominal), the nominal input
  /// bounds included, so that whatever a tick changed in `out` (robust tightening) does not
  /// carry over to the next, for the estimate x (state_size()) at time t: `ref` is sampled at
  /// t, t + dt, ..., t + N dt. Allocates nothing, throws nothing.
  void form(const Vec& x, const ReferenceSource& ref, double t, MpcParameters& out) noexcept;

  /// The MPC's first input (nu) -> the plant's command, for the state of the last form(): the
  /// full-state model's vertical thrust becomes the thrust along z_B
  /// (FullStateParameters::to_wrench), and the residual of the next tick is evaluated at this
  /// input's thrust (set_operating_thrust). The outer loop's acceleration is the command itself.
  void to_command(VecRef u) noexcept {
    if (!full_state_) return;
    if (std::isfinite(u(0))) full_.set_operating_thrust(u(0));
    full_.to_wrench(u);
  }
  /// The operating thrust the next form() uses (full-state model; unused otherwise).
  double operating_thrust() const { return full_.operating_thrust(); }
  void set_operating_thrust(double vertical_thrust) noexcept {
    full_.set_operating_thrust(vertical_thrust);
  }
  /// The whole plan (N nu, the QP's inputs, before to_command) of the last form()'s parameters,
  /// or clear_plan() when the tick had none (a fallback, a failed solve): the next form() takes
  /// the full-state residual along its predicted path (FullStateParameters::set_plan), the
  /// plan's age being the time between the two forms. Unused for the outer loop.
  void set_plan(ConstVecRef plan) noexcept {
    if (!wants_plan() || plan.size() != plan_.size()) return clear_plan();
    plan_ = plan;
    has_plan_ = true;
  }
  void clear_plan() noexcept { has_plan_ = false; }
  /// After a database query: the whole plan of a hit, none otherwise. The query must have had
  /// want_plan when wants_plan().
  void set_plan(const QueryResult& r, const QueryWorkspace& ws) noexcept {
    if (r.status == QueryStatus::kDatabase)
      set_plan(ws.plan());
    else
      clear_plan();
  }
  /// True when the parameters use whole plans (full-state model, state feedforward along the
  /// plan): callers then ask the database for them.
  bool wants_plan() const { return full_state_ && feedforward_.state && feedforward_.along_plan; }
  /// A new flight: no plan, the operating thrust back at hover.
  void reset() noexcept {
    has_plan_ = false;
    full_.reset_operating_thrust();
  }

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

}  // namespace epc
