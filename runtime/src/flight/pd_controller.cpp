#include "epc/flight/pd_controller.hpp"

#include <stdexcept>

namespace epc::flight {

PdController::PdController(const Vec3& kp, const Vec3& kd, const FeedforwardSwitch& feedforward)
    : kp_(kp), kd_(kd), feedforward_(feedforward) {
  if (!(kp.array() > 0).all() || !(kd.array() >= 0).all() || !kp.allFinite() || !kd.allFinite())
    throw std::invalid_argument("PD: expected positive finite kp and non-negative finite kd");
}

ControllerTick PdController::command(const Vec& x, const ReferenceSource& ref, double t,
                                     VecRef u) noexcept {
  StateReference r;
  ref.sample(t, r);
  Vec3 a = kp_.cwiseProduct(r.p - x.head<3>()) + kd_.cwiseProduct(r.v - x.segment<3>(3));
  if (feedforward_.input) a += r.flat.a;
  ControllerTick tick;
  tick.outcome = TickOutcome::kFailed;
  if (a.allFinite()) {  // else the previous command holds, as a rejected query's does
    last_ = a;
    tick.outcome = TickOutcome::kOptimal;
  }
  u.head<3>() = last_;
  counters_.count(tick);
  return tick;
}

}  // namespace epc::flight
