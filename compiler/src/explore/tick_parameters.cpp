#include "epc/compiler/explore/tick_parameters.hpp"

#include <stdexcept>

#include "epc/compiler/closed_loop.hpp"

namespace epc::compiler {

FlatOutput flat_output(const ReferenceSample& s) {
  FlatOutput f;
  f.a = s.a;
  f.j = s.j;
  f.s = s.s;
  f.yaw = s.yaw;
  f.yaw_rate = s.yaw_rate;
  f.yaw_acc = s.yaw_acc;
  return f;
}

TickParameters::TickParameters(const DatabaseData& data, const FeedforwardSwitch& feedforward)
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

void TickParameters::form(const Vec& x, const Trajectory& traj, double t, MpcParameters& out) {
  const MpcProblem& p = data_->problem;
  if (!full_state_) {
    outer_loop_parameters(p, x, traj, t, out);
    out.gu = gu_;
    if (!feedforward_.input) out.uref.setZero();  // the weights pull towards zero acceleration
    return;
  }
  for (int k = 0; k <= p.N; ++k) {
    const ReferenceSample s = traj.sample(t + k * p.dt);
    StateReference& r = refs_[static_cast<std::size_t>(k)];
    r.p = s.p;
    r.v = s.v;
    r.flat = flat_output(s);
  }
  if (has_plan_)
    full_.set_plan(plan_.data(), static_cast<int>(plan_.size()), t - t_form_);
  else
    full_.clear_plan();
  has_plan_ = false;
  t_form_ = t;
  full_.form(x, refs_.data(), feedforward_, out);
}

}  // namespace epc::compiler
