#pragma once
// The cascaded PD of the report's comparisons (section 2.6, fig. 2.2a): per axis,
//   a = kp .* (p_ref - p) + kd .* (v_ref - v)  (+ a_ref with input feedforward),
// an acceleration command for the attitude loop below it (the outer-loop model's input).
#include "epc/control/full_state_parameters.hpp"
#include "epc/flight/controller.hpp"

namespace epc::flight {

class PdController final : public Controller {
 public:
  /// Throws std::invalid_argument unless kp > 0 and kd >= 0, all finite.
  PdController(const Vec3& kp, const Vec3& kd, const FeedforwardSwitch& feedforward);

  int state_size() const override { return 6; }
  int input_size() const override { return 3; }
  double plan_dt() const override { return 0.0; }
  /// x: [p v] (at least 6 entries; a full-state estimate's first six are the same).
  ControllerTick command(const Vec& x, const ReferenceSource& ref, double t,
                         VecRef u) noexcept override;
  void reset() noexcept override { last_.setZero(); }

 private:
  Vec3 kp_, kd_;
  Vec3 last_ = Vec3::Zero();  // the last finite command
  FeedforwardSwitch feedforward_;
};

}  // namespace epc::flight
