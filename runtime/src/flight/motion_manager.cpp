#include "epc/flight/motion_manager.hpp"

#include <cmath>

namespace epc::flight {
namespace {

bool finite_piece(const PolynomialPiece& p) {
  if (!std::isfinite(p.duration) || !(p.duration > 0)) return false;
  for (const auto& ch : p.coefficients)
    for (const double c : ch)
      if (!std::isfinite(c)) return false;
  return true;
}

Vec3 piece_point(const PolynomialPiece& p, double tau) {
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    double v = 0.0;
    for (int k = TrajectoryManager::kDegree; k >= 0; --k) v = v * tau + p.coefficients[i][k];
    out(i) = v;
  }
  return out;
}

Refusal refusal_of(QueueStatus s) {
  switch (s) {
    case QueueStatus::kAccepted:
      return Refusal::kNone;
    case QueueStatus::kFull:
      return Refusal::kQueueFull;
    case QueueStatus::kInvalid:
      return Refusal::kInvalid;
    case QueueStatus::kUnreachable:
      return Refusal::kUnreachable;
  }
  return Refusal::kInvalid;
}

const char* queue_reason(QueueStatus s) {
  switch (s) {
    case QueueStatus::kFull:
      return "the trajectory manager is full";
    case QueueStatus::kUnreachable:
      return "no connector within the limits reaches it";
    default:
      return "invalid reference";
  }
}

}  // namespace

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kIdle:
      return "idle";
    case Mode::kTakeoff:
      return "takeoff";
    case Mode::kHover:
      return "hover";
    case Mode::kTrajectory:
      return "trajectory";
    case Mode::kStep:
      return "step";
    case Mode::kLand:
      return "land";
    case Mode::kEmergency:
      return "emergency";
  }
  return "unknown";
}

const char* to_string(EventKind e) {
  switch (e) {
    case EventKind::kTakeoff:
      return "takeoff";
    case EventKind::kHold:
      return "hold";
    case EventKind::kTrajectory:
      return "trajectory";
    case EventKind::kStep:
      return "step";
    case EventKind::kLand:
      return "land";
    case EventKind::kEmergency:
      return "emergency";
    case EventKind::kReset:
      return "reset";
  }
  return "unknown";
}

const char* to_string(Refusal r) {
  switch (r) {
    case Refusal::kNone:
      return "accepted";
    case Refusal::kMode:
      return "not in this mode";
    case Refusal::kInvalid:
      return "invalid";
    case Refusal::kGeofence:
      return "outside the geofence";
    case Refusal::kNotOnGround:
      return "not on the ground";
    case Refusal::kEstimate:
      return "no valid estimate";
    case Refusal::kQueueFull:
      return "trajectory queue full";
    case Refusal::kUnreachable:
      return "unreachable within the limits";
  }
  return "unknown";
}

const char* to_string(Cause c) {
  switch (c) {
    case Cause::kEvent:
      return "event";
    case Cause::kArrived:
      return "arrived";
    case Cause::kTouchdown:
      return "touchdown";
    case Cause::kTrajectoryDone:
      return "trajectory done";
    case Cause::kStepDone:
      return "step done";
    case Cause::kTimeout:
      return "timeout";
    case Cause::kEstimateNonFinite:
      return "estimate non-finite";
    case Cause::kEstimateStale:
      return "estimate stale";
    case Cause::kControllerFailed:
      return "controller failed";
    case Cause::kGeofence:
      return "geofence";
  }
  return "unknown";
}

bool MotionManager::accepts(Mode mode, EventKind event, Mode* next, const char** reason) {
  using E = EventKind;
  using M = Mode;
  const char* why = nullptr;
  M to = mode;
  if (event == E::kEmergency) {
    if (mode == M::kEmergency)
      why = "already in an emergency";
    else
      to = M::kEmergency;
  } else if (mode == M::kEmergency) {
    if (event == E::kReset)
      to = M::kIdle;
    else
      why = "emergency: land and reset first";
  } else if (event == E::kReset) {
    why = "reset leaves an emergency only";
  } else {
    switch (mode) {
      case M::kIdle:
        if (event == E::kTakeoff)
          to = M::kTakeoff;
        else
          why = "on the ground: take off first";
        break;
      case M::kTakeoff:
        if (event == E::kLand)
          to = M::kLand;
        else if (event == E::kTakeoff)
          why = "already taking off";
        else
          why = "taking off: wait for the hover";
        break;
      case M::kHover:
      case M::kTrajectory:
      case M::kStep:
        if (event == E::kTakeoff) {
          why = "already airborne";
        } else if (event == E::kHold) {
          to = M::kHover;
        } else if (event == E::kLand) {
          to = M::kLand;
        } else if (event == E::kTrajectory) {
          if (mode == M::kStep)
            why = "a step runs to its end: hold first";
          else
            to = M::kTrajectory;
        } else {  // step
          if (mode == M::kHover)
            to = M::kStep;
          else
            why = mode == M::kStep ? "a step is running" : "a step starts from the hover";
        }
        break;
      case M::kLand:
        if (event == E::kHold)
          to = M::kHover;  // a go-around
        else if (event == E::kLand)
          why = "already landing";
        else
          why = "landing: hold to go around first";
        break;
      case M::kEmergency:
        break;
    }
  }
  if (next) *next = to;
  if (reason) *reason = why ? why : "";
  return why == nullptr;
}

MotionManager::MotionManager(const MotionConfig& config, Controller& controller,
                             const Vec& blind_command)
    : config_(config),
      controller_(&controller),
      blind_(blind_command),
      reference_(config.trajectory_capacity, config.limits),
      log_(static_cast<std::size_t>(std::max(1, config.log_capacity))) {
  if (blind_.size() != controller.input_size()) blind_ = Vec::Zero(controller.input_size());
  if (!blind_.allFinite()) blind_.setZero();
}

const Transition& MotionManager::transition(int i) const {
  const int n = static_cast<int>(log_.size());
  return log_[static_cast<std::size_t>((log_head_ + i) % n)];
}

void MotionManager::enter(double now, Mode to, Cause cause, std::uint32_t id) noexcept {
  const int n = static_cast<int>(log_.size());
  Transition& t = log_[static_cast<std::size_t>((log_head_ + log_count_) % n)];
  t.time = now;
  t.from = mode();
  t.to = to;
  t.cause = cause;
  t.event_id = id;
  if (log_count_ < n)
    ++log_count_;
  else
    log_head_ = (log_head_ + 1) % n;
  ++log_total_;
  mode_.store(to, std::memory_order_relaxed);
  mode_since_ = now;
}

bool MotionManager::inside_fence(const Vec3& p) const {
  return (p.array() >= config_.fence_min.array()).all() &&
         (p.array() <= config_.fence_max.array()).all();
}

bool MotionManager::on_ground(const Vec& x) const {
  return std::abs(x(2) - config_.ground_z) <= config_.ground_tolerance &&
         x.segment<3>(3).norm() <= config_.touchdown_speed;
}

StateReference MotionManager::reference_at(double t) const {
  StateReference r;
  reference_.sample(t, r);
  return r;
}

QueueStatus MotionManager::hold_from_now(double now, const Vec3& p, double yaw) noexcept {
  reference_.advance(now);
  reference_.truncate(now);
  return reference_.push_hold(now, p, yaw, 0.0);
}

void MotionManager::enter_emergency(double now, Cause cause, std::uint32_t id) noexcept {
  enter(now, Mode::kEmergency, cause, id);
  // Descend to the ground below the reference, joined where the reference is now. When no
  // connector joins it (full, unreachable), hold the reference's point: the controller keeps
  // the vehicle there until the operator acts.
  const StateReference r = reference_at(now);
  const Vec3 ground(r.p(0), r.p(1), config_.ground_z);
  if (hold_from_now(now, ground, r.flat.yaw) != QueueStatus::kAccepted)
    reference_.reset(now, r.p, r.flat.yaw);
}

void MotionManager::answer(const MotionEvent& e, double now, Refusal r,
                           const char* reason) noexcept {
  EventAnswer a;
  a.id = e.id;
  a.kind = e.kind;
  a.accepted = r == Refusal::kNone;
  a.refusal = r;
  a.reason = reason;
  a.time = now;
  a.mode = mode();
  if (!answers_.push(a)) ++dropped_answers_;
}

void MotionManager::handle(double now, const Vec& x, const MotionEvent& e) noexcept {
  Mode next;
  const char* reason = "";
  if (!accepts(mode(), e.kind, &next, &reason)) return answer(e, now, Refusal::kMode, reason);
  const Refusal r = apply(now, x, e, next, &reason);
  answer(e, now, r, r == Refusal::kNone ? "accepted" : reason);
}

Refusal MotionManager::apply(double now, const Vec& x, const MotionEvent& e, Mode next,
                             const char** reason) noexcept {
  const bool needs_target =
      e.kind == EventKind::kTakeoff || e.kind == EventKind::kHold || e.kind == EventKind::kStep;
  if (needs_target) {
    if (!e.target.allFinite() || !std::isfinite(e.yaw) || std::isnan(e.duration)) {
      *reason = "non-finite target, yaw or duration";
      return Refusal::kInvalid;
    }
    if (!inside_fence(e.target)) {
      *reason = "the target is outside the geofence";
      return Refusal::kGeofence;
    }
  }
  if (e.kind == EventKind::kTrajectory) {
    if (!finite_piece(e.piece)) {
      *reason = "the piece is not finite or has no duration";
      return Refusal::kInvalid;
    }
    for (int k = 0; k <= 32; ++k)
      if (!inside_fence(piece_point(e.piece, e.piece.duration * k / 32.0))) {
        *reason = "the piece leaves the geofence";
        return Refusal::kGeofence;
      }
  }
  if (e.kind != EventKind::kEmergency && !estimate_ok_) {
    *reason = "no valid estimate this tick";
    return Refusal::kEstimate;
  }
  QueueStatus s = QueueStatus::kAccepted;
  const StateReference r = reference_at(now);
  switch (e.kind) {
    case EventKind::kTakeoff: {
      if (!on_ground(x)) {
        *reason = "takeoff starts on the ground";
        return Refusal::kNotOnGround;
      }
      if (e.target(2) < config_.ground_z + config_.ground_tolerance) {
        *reason = "the takeoff target is not above the ground";
        return Refusal::kInvalid;
      }
      reference_.reset(now, x.head<3>(), e.yaw);
      s = reference_.push_hold(now, e.target, e.yaw, 0.0);
      if (s != QueueStatus::kAccepted) reference_.reset(now, x.head<3>(), e.yaw);
      break;
    }
    case EventKind::kHold:
      s = hold_from_now(now, e.target, e.yaw);
      break;
    case EventKind::kTrajectory:
      if (mode() != Mode::kTrajectory) {
        reference_.advance(now);
        reference_.truncate(now);
      }
      s = reference_.push_polynomial(now, e.piece);
      break;
    case EventKind::kStep:
      reference_.advance(now);
      reference_.truncate(now);
      s = reference_.push_step(now, e.target, e.yaw,
                               e.duration > 0 ? e.duration : config_.step_duration);
      break;
    case EventKind::kLand:
      s = hold_from_now(now, Vec3(r.p(0), r.p(1), config_.ground_z), r.flat.yaw);
      break;
    case EventKind::kEmergency:
      enter_emergency(now, Cause::kEvent, e.id);
      return Refusal::kNone;
    case EventKind::kReset:
      if (!on_ground(x)) {
        *reason = "reset needs the vehicle on the ground";
        return Refusal::kNotOnGround;
      }
      reference_.reset(now, x.head<3>(), r.flat.yaw);
      motors_ = false;
      break;
  }
  if (s != QueueStatus::kAccepted) {
    *reason = queue_reason(s);
    return refusal_of(s);
  }
  if (e.kind == EventKind::kTakeoff) {
    takeoff_target_ = e.target;
    motors_ = true;
    controller_->reset();
  }
  if (next != mode()) enter(now, next, Cause::kEvent, e.id);  // else a new hold, an appended piece
  if (next == Mode::kTrajectory || next == Mode::kStep) mode_end_ = reference_.end_time();
  return Refusal::kNone;
}

void MotionManager::progress(double now, const Vec& x) noexcept {
  if (!estimate_ok_) return;
  const Mode m = mode();
  const Vec3 p = x.head<3>(), v = x.segment<3>(3);
  const bool touchdown = std::abs(p(2) - config_.ground_z) <= config_.touchdown_height &&
                         v.norm() <= config_.touchdown_speed;
  switch (m) {
    case Mode::kTakeoff:
      if ((p - takeoff_target_).norm() <= config_.arrive_position &&
          v.norm() <= config_.arrive_speed)
        enter(now, Mode::kHover, Cause::kArrived);
      else if (now - mode_since_ > config_.takeoff_timeout) {
        const StateReference r = reference_at(now);
        hold_from_now(now, Vec3(r.p(0), r.p(1), config_.ground_z), r.flat.yaw);
        enter(now, Mode::kLand, Cause::kTimeout);
      }
      break;
    case Mode::kTrajectory:
      if (now >= mode_end_) enter(now, Mode::kHover, Cause::kTrajectoryDone);
      break;
    case Mode::kStep:
      if (now >= mode_end_) enter(now, Mode::kHover, Cause::kStepDone);
      break;
    case Mode::kLand:
      if (touchdown) {
        motors_ = false;
        reference_.reset(now, p, reference_at(now).flat.yaw);
        enter(now, Mode::kIdle, Cause::kTouchdown);
      } else if (now - mode_since_ > config_.land_timeout) {
        enter_emergency(now, Cause::kTimeout);
      }
      break;
    case Mode::kEmergency:
      if (touchdown && motors_) motors_ = false;  // stays latched until a reset
      break;
    default:
      break;
  }
}

MotionOutput MotionManager::tick(double now, const Vec& x, double estimate_time,
                                 VecRef u) noexcept {
  MotionOutput out;
  const bool finite = x.size() == controller_->state_size() && x.allFinite() &&
                      std::isfinite(estimate_time) && std::isfinite(now);
  const bool fresh =
      finite && now - estimate_time <= config_.estimate_timeout && estimate_time <= now + 1e-9;
  estimate_ok_ = fresh;
  const Mode m = mode();
  const bool airborne = m != Mode::kIdle && m != Mode::kEmergency;
  if (m != Mode::kEmergency) {
    if (!finite)
      enter_emergency(now, Cause::kEstimateNonFinite);
    else if (!fresh)
      enter_emergency(now, Cause::kEstimateStale);
    else if (airborne && !inside_fence(x.head<3>()))
      enter_emergency(now, Cause::kGeofence);
    if (mode() == Mode::kEmergency && m == Mode::kIdle) motors_ = false;  // stays on the ground
  }
  for (; out.events < config_.events_per_tick; ++out.events) {
    MotionEvent e;
    if (!events_.pop(e)) break;
    handle(now, x, e);
  }
  progress(now, x);
  out.mode = mode();
  out.motors = motors_;
  if (!motors_) {
    u.setZero();
    return out;
  }
  reference_.advance(now);
  if (estimate_ok_) {
    out.tick = controller_->command(x, reference_, now, u);
    out.from_controller = out.tick.ok();
    if (!out.tick.ok() && mode() != Mode::kEmergency) {
      enter_emergency(now, Cause::kControllerFailed);
      out.mode = mode();
    }
  }
  if (!out.from_controller) u = blind_;
  return out;
}

}  // namespace epc::flight
