#include "epc/control/tick_former.hpp"

#include <stdexcept>
#include <string>

#include "epc/control/outer_loop_parameters.hpp"

namespace epc {

TickFormer::TickFormer(const DatabaseData& data, const FeedforwardSwitch& feedforward)
    : data_(&data), feedforward_(feedforward), full_(data.problem, data.vehicle) {
  if (data.model == "full_state") {
    if (!full_.valid())
      throw std::invalid_argument("full-state parameters: the problem is not 12 x 4");
    full_state_ = true;
    state_size_ = 12;
    refs_.resize(static_cast<std::size_t>(data.problem.N) + 1);
    plan_ = Vec::Zero(static_cast<Index>(data.problem.N) * data.problem.nu);
  } else if (data.model != "outer_loop") {
    throw std::invalid_argument("no closed-loop parameters for model '" + data.model +
                                "' (expected outer_loop or full_state)");
  } else {
    gu_ = data.problem.stacked_gu();
  }
}

void TickFormer::form(const Vec& x, const ReferenceSource& ref, double t,
                      MpcParameters& out) noexcept {
  const MpcProblem& p = data_->problem;
  if (!full_state_) {
    outer_loop_parameters(
        p, x, t,
        [&ref](double when) {
          StateReference s;
          ref.sample(when, s);
          TranslationalReference r;
          r.p = s.p;
          r.v = s.v;
          r.a = s.flat.a;
          return r;
        },
        feedforward_.input, out);
    out.gu = gu_;
    return;
  }
  for (int k = 0; k <= p.N; ++k) ref.sample(t + k * p.dt, refs_[static_cast<std::size_t>(k)]);
  if (has_plan_)
    full_.set_plan(plan_.data(), static_cast<int>(plan_.size()), t - t_form_);
  else
    full_.clear_plan();
  has_plan_ = false;
  t_form_ = t;
  full_.form(x, refs_.data(), feedforward_, out);
}

}  // namespace epc
