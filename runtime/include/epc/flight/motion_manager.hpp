#pragma once
// The motion manager of report chapter 5 (fig. 5.1): the finite-state machine that moves the
// vehicle between its modes, fed by events from planners and by what it sees each tick (the
// estimate, the controller's outcome, the geofence), and that drives the trajectory manager
// and the controller wrapper.
//
// Modes: idle (on the ground, motors off), takeoff, hover (an open hold), trajectory
// (polynomial pieces), step (a deliberate jump of the reference, held for a while), land, and
// emergency. Events: takeoff, hold, trajectory, step, land, emergency, reset. Which event each
// mode accepts is one table (accepts()); every event is answered, accepted or refused with a
// reason (EventAnswer), through a bounded queue the planner polls. A mode's reference joins
// the current one without a jump (TrajectoryManager::truncate, then a connector), except a
// step, which jumps on purpose.
//
// Automatic transitions (each logged with its cause):
//   takeoff -> hover       within arrive_position of the target and slower than arrive_speed
//   takeoff -> land        takeoff_timeout after the takeoff began
//   trajectory -> hover    the last queued piece ended
//   step -> hover          the step's hold ended
//   land -> idle           within touchdown_height of the ground, slower than touchdown_speed
//   land -> emergency      land_timeout after the landing began
//   any -> emergency       within the same tick: an estimate that is non-finite (or of the
//                          wrong size), stale (older than estimate_timeout), a controller tick
//                          that failed, a position outside the geofence (airborne modes)
// In the emergency mode the vehicle descends to the ground below its reference with the
// controller while the estimate and the controller work, and flies the configured blind
// command otherwise; after touchdown the motors stop, and a reset event (on the ground, with a
// valid estimate) returns to idle.
//
// tick() runs on the control thread and allocates and throws nothing; post() and
// poll_answer() may be called from any thread. The transition log is a fixed ring read from
// the control thread.
#include <atomic>
#include <cstdint>
#include <vector>

#include "epc/flight/bounded_queue.hpp"
#include "epc/flight/controller.hpp"
#include "epc/flight/trajectory_manager.hpp"

namespace epc::flight {

enum class Mode : std::uint8_t { kIdle, kTakeoff, kHover, kTrajectory, kStep, kLand, kEmergency };
inline constexpr int kModeCount = 7;
const char* to_string(Mode m);

enum class EventKind : std::uint8_t {
  kTakeoff,     ///< climb from the ground to `target`
  kHold,        ///< hover at `target` (an open hold)
  kTrajectory,  ///< fly `piece` (appended to the pieces queued in trajectory mode)
  kStep,        ///< jump the reference to `target` and hold it for `duration`
  kLand,        ///< descend to the ground below the reference
  kEmergency,   ///< the operator's emergency: descend now, latched until a reset
  kReset,       ///< leave the emergency (on the ground, with a valid estimate)
};
inline constexpr int kEventCount = 7;
const char* to_string(EventKind e);

struct MotionEvent {
  EventKind kind = EventKind::kHold;
  std::uint32_t id = 0;  ///< the sender's, echoed in the answer
  Vec3 target = Vec3::Zero();
  double yaw = 0.0;
  double duration = 0.0;  ///< step: how long it is held (<= 0: MotionConfig::step_duration)
  PolynomialPiece piece;  ///< trajectory
};

/// Why an event was refused.
enum class Refusal : std::uint8_t {
  kNone,         ///< accepted
  kMode,         ///< the current mode does not take this event (accepts())
  kInvalid,      ///< a non-finite target, yaw, duration or piece
  kGeofence,     ///< the target (or a point of the piece) is outside the geofence
  kNotOnGround,  ///< takeoff or reset away from the ground
  kEstimate,     ///< no valid estimate this tick
  kQueueFull,    ///< the trajectory manager has no room
  kUnreachable,  ///< no connector within the limits joins it
};
const char* to_string(Refusal r);

struct EventAnswer {
  std::uint32_t id = 0;
  EventKind kind = EventKind::kHold;
  bool accepted = false;
  Refusal refusal = Refusal::kNone;
  const char* reason = "";  ///< a sentence for the operator (a string literal)
  double time = 0.0;        ///< the tick that handled it
  Mode mode = Mode::kIdle;  ///< the mode after it
};

/// What caused a transition.
enum class Cause : std::uint8_t {
  kEvent,
  kArrived,    ///< takeoff reached its target
  kTouchdown,  ///< landing reached the ground
  kTrajectoryDone,
  kStepDone,
  kTimeout,            ///< takeoff or landing took too long
  kEstimateNonFinite,  ///< also an estimate of the wrong size
  kEstimateStale,
  kControllerFailed,
  kGeofence,
};
const char* to_string(Cause c);

struct Transition {
  double time = 0.0;
  Mode from = Mode::kIdle, to = Mode::kIdle;
  Cause cause = Cause::kEvent;
  std::uint32_t event_id = 0;  ///< for kEvent
};

struct MotionConfig {
  double ground_z = 0.0;           ///< [m] the ground's height (world z up)
  double ground_tolerance = 0.10;  ///< [m] on the ground: within this of ground_z
  double estimate_timeout = 0.05;  ///< [s] an estimate older than this is stale
  Vec3 fence_min = Vec3(-50, -50, -1), fence_max = Vec3(50, 50, 30);  ///< geofence box [m]
  double takeoff_timeout = 15.0, land_timeout = 30.0;                 ///< [s]
  double arrive_position = 0.05, arrive_speed = 0.10;                 ///< takeoff done [m, m/s]
  double touchdown_height = 0.05, touchdown_speed = 0.30;             ///< landed [m, m/s]
  double step_duration = 5.0;    ///< [s] a step's hold when its event gives none
  int events_per_tick = 4;       ///< most events handled per tick
  int trajectory_capacity = 32;  ///< segments of the trajectory manager
  int log_capacity = 64;         ///< transitions kept (the oldest are overwritten)
  ConnectorLimits limits;        ///< of every connector the manager asks for
};

struct MotionOutput {
  Mode mode = Mode::kIdle;
  /// False on the ground (idle, or an emergency after touchdown): the command is zero.
  bool motors = false;
  /// True when the command is the controller's; false for zero (motors off) or the blind
  /// command (no valid estimate, or the controller failed this tick).
  bool from_controller = false;
  ControllerTick tick;  ///< the controller's, when it ran
  int events = 0;       ///< events handled this tick
};

class MotionManager {
 public:
  static constexpr std::size_t kEventQueue = 32, kAnswerQueue = 64;

  /// `controller` (not owned) flies every airborne mode; `blind_command` (its input size) is
  /// what the emergency mode sends when nothing better is possible (e.g. a slow descent's
  /// acceleration or thrust). Starts idle. Allocates.
  MotionManager(const MotionConfig& config, Controller& controller, const Vec& blind_command);

  /// Queues an event for the next tick; false (nothing queued) when the queue is full. Any
  /// thread.
  bool post(const MotionEvent& event) noexcept { return events_.push(event); }
  /// The oldest answer not yet read; false when none. Any thread. Answers that found the answer
  /// queue full are counted in dropped_answers().
  bool poll_answer(EventAnswer& out) noexcept { return answers_.pop(out); }

  /// One control tick at time `now` with the estimate `x` (the controller's state) taken at
  /// `estimate_time`: checks the estimate and the geofence, handles queued events, moves the
  /// mode on, and writes the command into `u` (the controller's input size).
  MotionOutput tick(double now, const Vec& x, double estimate_time, VecRef u) noexcept;

  Mode mode() const { return mode_.load(std::memory_order_relaxed); }
  /// The table of chapter 5's mode machine: the mode `event` leads to from `mode`, or false
  /// with the reason when `mode` refuses it (guards on the event's content and the vehicle's
  /// state come on top).
  static bool accepts(Mode mode, EventKind event, Mode* next, const char** reason);

  const TrajectoryManager& reference() const { return reference_; }
  /// The transition log, oldest first (at most log_capacity; total_transitions() counts all).
  int transitions() const { return log_count_; }
  const Transition& transition(int i) const;
  long total_transitions() const { return log_total_; }
  long dropped_answers() const { return dropped_answers_; }
  const MotionConfig& config() const { return config_; }

 private:
  void handle(double now, const Vec& x, const MotionEvent& e) noexcept;
  Refusal apply(double now, const Vec& x, const MotionEvent& e, Mode next,
                const char** reason) noexcept;
  void progress(double now, const Vec& x) noexcept;
  void enter(double now, Mode to, Cause cause, std::uint32_t id = 0) noexcept;
  void enter_emergency(double now, Cause cause, std::uint32_t id = 0) noexcept;
  /// Cuts the reference at now and joins a hold at p: the interruption of a mode.
  QueueStatus hold_from_now(double now, const Vec3& p, double yaw) noexcept;
  bool inside_fence(const Vec3& p) const;
  bool on_ground(const Vec& x) const;
  StateReference reference_at(double t) const;
  void answer(const MotionEvent& e, double now, Refusal r, const char* reason) noexcept;

  MotionConfig config_;
  Controller* controller_;
  Vec blind_;
  TrajectoryManager reference_;
  BoundedQueue<MotionEvent, kEventQueue> events_;
  BoundedQueue<EventAnswer, kAnswerQueue> answers_;
  std::atomic<Mode> mode_{Mode::kIdle};
  bool estimate_ok_ = false;
  bool motors_ = false;
  double mode_since_ = 0.0;  // when the current mode was entered
  double mode_end_ = 0.0;    // trajectory, step: when the mode's reference ends
  Vec3 takeoff_target_ = Vec3::Zero();
  std::vector<Transition> log_;
  int log_head_ = 0, log_count_ = 0;
  long log_total_ = 0;
  long dropped_answers_ = 0;
};

}  // namespace epc::flight
