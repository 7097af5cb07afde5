#pragma once
// The controller wrapper of report chapter 5 (fig. 5.1): every controller the vehicle can fly
// behind one interface, so that the motion manager switches between them and the simulator
// flies exactly the code that flies onboard. A controller forms its command from the state
// estimate and the trajectory manager's reference each tick:
//   - EpcController (epc_controller.hpp): a compiled database queried with its fallback
//     (report sections 2.5-2.6, 3.3.1);
//   - MpcController (mpc_controller.hpp): the plain linear MPC, its QP solved every tick (the
//     baseline of chapter 5 and the reference EPC must equal);
//   - PdController (pd_controller.hpp): the cascaded position PD.
// Each has its feedforward switchable (FeedforwardSwitch). After construction command()
// allocates nothing and throws nothing: what went wrong is in the tick's outcome, which the
// motion manager reads to decide on the emergency mode.
#include <cstdint>

#include "epc/control/reference_source.hpp"
#include "epc/mpc/condensed.hpp"
#include "epc/types.hpp"

namespace epc::flight {

/// How a tick's command was made.
enum class TickOutcome : std::uint8_t {
  kOptimal,     ///< the exact MPC command (a database hit or a solved QP) or the PD law
  kFallback,    ///< a miss answered by a solve or the soft-constrained fallback (eq. 2.36-2.37)
  kLastResort,  ///< the clipped unconstrained law: the fallback failed too
  kFailed,      ///< no usable command (parameters rejected, a non-finite command)
};
const char* to_string(TickOutcome o);

struct ControllerTick {
  TickOutcome outcome = TickOutcome::kFailed;
  int candidates = 0;  ///< stored controllers checked (EpcController)
  /// True when command() wrote a usable command: finite, from the controller's law or its
  /// fallback. False for kFailed, where `u` holds the previous command or the database's safe
  /// input (a finite input), which the caller should not fly for long.
  bool ok() const { return outcome != TickOutcome::kFailed; }
};

/// Tick counts by outcome, kept by every controller.
struct ControllerCounters {
  long ticks = 0;
  long optimal = 0, fallback = 0, last_resort = 0, failed = 0;
  long candidates = 0;
  void count(const ControllerTick& t) {
    ++ticks;
    candidates += t.candidates;
    switch (t.outcome) {
      case TickOutcome::kOptimal:
        ++optimal;
        break;
      case TickOutcome::kFallback:
        ++fallback;
        break;
      case TickOutcome::kLastResort:
        ++last_resort;
        break;
      case TickOutcome::kFailed:
        ++failed;
        break;
    }
  }
};

/// What changes a tick's QP parameters after they are formed and before they are solved or
/// queried, and learns from the command that was flown: robust tightening of the bounds (report
/// section 3.2) and a disturbance observer or learner adding its estimate to c~ (chapter 4;
/// the observer wrapper of fig. 5.1, observer_wrapper.hpp). Must not allocate or throw.
class ParameterAdjustment {
 public:
  virtual ~ParameterAdjustment() = default;
  /// Changes this tick's freshly formed parameters in place, for the estimate x.
  virtual void apply(const Vec& x, MpcParameters& theta) noexcept = 0;
  /// The command flown this tick (nu, as sent to the plant).
  virtual void applied(ConstVecRef u) noexcept = 0;
};

class Controller {
 public:
  virtual ~Controller() = default;
  /// The estimate's size (6 for the outer loop, 12 for the full-state model) and the command's
  /// (3: acceleration; 4: thrust and torques).
  virtual int state_size() const = 0;
  virtual int input_size() const = 0;
  /// The step of the plan (the problem's dt; 0 for controllers without one).
  virtual double plan_dt() const = 0;
  /// Writes the command for the estimate x (state_size()) at time t into u (input_size()),
  /// the reference sampled from `ref` over the horizon.
  virtual ControllerTick command(const Vec& x, const ReferenceSource& ref, double t,
                                 VecRef u) noexcept = 0;
  /// The whole plan (N nu, the QP's inputs before the command mapping, u_0 first) of the last
  /// command(), or nullptr when it had none (a miss, a failed solve, a controller without one).
  virtual const Vec* last_plan() const noexcept { return nullptr; }
  /// A new flight: forget the last tick (warm starts, plans, the previous controller).
  virtual void reset() noexcept {}

  /// Not owned; null for none. Applied by the QP controllers, ignored by the PD.
  void set_adjustment(ParameterAdjustment* adjustment) { adjust_ = adjustment; }
  ParameterAdjustment* adjustment() const { return adjust_; }
  const ControllerCounters& counters() const { return counters_; }

 protected:
  ParameterAdjustment* adjust_ = nullptr;
  ControllerCounters counters_;
};

}  // namespace epc::flight
