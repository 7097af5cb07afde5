#include "epc/control/full_state_parameters.hpp"

#include <algorithm>
#include <cmath>

#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/rotation.hpp"

namespace epc {

FullStateParameters::FullStateParameters(const MpcProblem& problem, const VehicleParams& vehicle)
    : problem_(&problem), vehicle_(vehicle), model_(vehicle) {
  valid_ = problem.nx == FullStateModel::kNx && problem.nu == FullStateModel::kNu &&
           problem.N >= 1 && problem.dt > 0;
  Ac_ = Mat::Zero(12, 12);
  Bc_ = Mat::Zero(12, 4);
  uh_ = model_.hover_input();
  model_.jacobians(Vec::Zero(12), uh_, Ac_, Bc_);
  gu_ = problem.stacked_gu();
  u_true_ = uh_;
  u_op_ = uh_;
  thrust_op_ = uh_(0);
  gamma_ = zoh_integral(Ac_, problem.dt);
  xc_ = Vec::Zero(12);
  xdot_ = Vec::Zero(12);
  d_ = Vec::Zero(12);
  xr_ = Vec::Zero(12);
  uff_ = Mat::Zero(4, problem.N + 1);
}

void FullStateParameters::form(ConstVecRef x, const StateReference* refs,
                               const FeedforwardSwitch& feedforward, MpcParameters& out) {
  const MpcProblem& p = *problem_;
  const int N = p.N;
  const double psi0 = x(8);
  const double c0 = std::cos(psi0), s0 = std::sin(psi0);
  // World -> yaw-aligned frame: rotation by -psi0 about z.
  const auto align = [c0, s0](const Vec3& w) {
    return Vec3(c0 * w.x() + s0 * w.y(), -s0 * w.x() + c0 * w.y(), w.z());
  };
  xc_.segment<3>(0) = align(x.segment<3>(0));
  xc_.segment<3>(3) = align(x.segment<3>(3));
  xc_(6) = x(6);
  xc_(7) = x(7);
  xc_(8) = 0.0;
  xc_.segment<3>(9) = x.segment<3>(9);

  // c = Gamma (f(x_c, u_h) - Bc u_h): the exact free motion from x_c to first order, with the
  // hover input in vertical-thrust terms (the true thrust that holds m g vertically).
  thrust_scale_ = 1.0 / std::max(kMinVerticalShare, std::cos(x(6)) * std::cos(x(7)));
  // The thrust it is evaluated at is the operating thrust (the last command's, see
  // set_operating_thrust): the horizontal push of the thrust at the current tilt,
  // F_v tan(theta) / m, is then exact at the thrust the vehicle is about to use, where the
  // hover Jacobian would leave a bilinear error (F_v - m g) tan(theta) / m in every step.
  u_op_ = uh_;
  u_op_(0) = thrust_op_;
  u_true_ = u_op_;
  u_true_(0) *= thrust_scale_;
  model_.f(xc_, u_true_, xdot_);
  d_.noalias() = xdot_ - Bc_ * u_op_;
  out.c.noalias() = gamma_ * d_;

  // Yaw references relative to psi0, continuous over the horizon even across +-pi.
  const double yaw_offset = wrap_angle(refs[1].flat.yaw - psi0) - refs[1].flat.yaw;
  Feedforward ff;
  for (int k = 0; k <= N; ++k) {
    const StateReference& ref = refs[k];
    if (feedforward.state || feedforward.input) flat_feedforward(vehicle_, ref.flat, ff);
    if (k >= 1) {
      xr_.segment<3>(0) = align(ref.p);
      xr_.segment<3>(3) = align(ref.v);
      if (feedforward.state) {
        xr_(6) = ff.attitude(0);
        xr_(7) = ff.attitude(1);
        xr_.segment<3>(9) = ff.body_rates;
      } else {
        xr_(6) = 0.0;
        xr_(7) = 0.0;
        xr_.segment<3>(9).setZero();
      }
      xr_(8) = ref.flat.yaw + yaw_offset;
      out.r.segment(static_cast<Index>(k - 1) * 12, 12) = xr_ - xc_;
    }
    if (feedforward.input) {
      uff_(0, k) = ff.thrust * ff.rotation(2, 2);  // vertical component of the flatness thrust
      uff_.col(k).tail<3>() = feedforward_torque(vehicle_, ff);
    }
  }
  // The input is held over each step: its reference is the flatness input averaged over the
  // step (trapezoid), not the value at the step's start, which would lag the reference by
  // half a step.
  for (int k = 0; k < N; ++k) {
    auto u = out.uref.segment(static_cast<Index>(k) * 4, 4);
    if (feedforward.input)
      u = 0.5 * (uff_.col(k) + uff_.col(k + 1));
    else
      u = uh_;
  }
  p.deviation_state_bounds(xc_, out.gx);
  out.gu = gu_;
}

}  // namespace epc
