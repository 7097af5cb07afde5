#include "epc/control/attitude_parameters.hpp"

#include <algorithm>
#include <cmath>

#include "epc/dynamics/rotation.hpp"

namespace epc {
namespace {

bool close(const Mat& a, const Mat& b, double rel) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  return (a - b).cwiseAbs().maxCoeff() <= rel * std::max(1.0, b.cwiseAbs().maxCoeff());
}

}  // namespace

AttitudeParameters::AttitudeParameters(const MpcProblem& problem, const VehicleParams& vehicle,
                                       const AttitudeParameterOptions& options)
    : problem_(&problem), model_(vehicle), options_(options) {
  constexpr int nx = InnerLoopModel::kNx, nu = InnerLoopModel::kNu;
  Ac_ = Mat::Zero(nx, nx);
  Mat Bc = Mat::Zero(nx, nu);
  u0_ = Vec::Zero(nu);
  xc_ = Vec::Zero(nx);
  xdot_ = Vec::Zero(nx);
  // Hover: zero attitude and rates, zero torque (InnerLoopModel::hover_input).
  model_.jacobians(xc_, u0_, Ac_, Bc);
  if (problem.nx != nx || problem.nu != nu) {
    error_ =
        "the problem is not an inner-loop problem: expected nx = 6 (attitude, rates) and "
        "nu = 3 (torques)";
    return;
  }
  if (problem.N < 1 || !(problem.dt > 0.0) || !std::isfinite(problem.dt)) {
    error_ = "the problem needs a horizon N >= 1 and a positive finite step dt";
    return;
  }
  gamma_ = zoh_integral(Ac_, problem.dt);
  // The affine term below is only consistent with the stored (A, B) if they are the
  // zero-order hold of the same hover Jacobians: A = I + Ac Gamma_d, B = Gamma_d Bc.
  const Mat A = Mat::Identity(nx, nx) + Ac_ * gamma_;
  const Mat B = gamma_ * Bc;
  if (!close(problem.A, A, 1e-9) || !close(problem.B, B, 1e-9)) {
    error_ =
        "the problem's A and B are not the zero-order hold of the inner-loop model about "
        "hover at its dt for this vehicle's inertia";
    return;
  }
  gu_ = problem.stacked_gu();
}

bool AttitudeParameters::form(ConstVecRef state, const AttitudeTarget* targets, int count,
                              MpcParameters& out) {
  if (error_ != nullptr || targets == nullptr || count < 1) return false;
  if (state.size() != 12 && state.size() != 6) return false;
  const MpcProblem& p = *problem_;
  const int N = p.N;
  if (out.r.size() != 6 * N || out.c.size() != 6 || out.uref.size() != 3 * N ||
      out.gx.size() != p.state_constraint_count() || out.gu.size() != gu_.size())
    return false;
  const auto xs = state.tail<6>();  // [phi theta psi w] in both layouts
  if (!xs.allFinite()) return false;
  xc_ = xs;

  // eq. 2.25: c~ = Gamma_d f(x_c, 0), the exact free motion from x_c to first order (Euler-rate
  // kinematics eq. 2.9 and the gyroscopic term of eq. 2.8 at the current state).
  model_.f(xc_, u0_, xdot_);
  out.c.noalias() = gamma_ * xdot_;

  const auto target = [targets, count](int j) -> const AttitudeTarget& {
    return targets[std::min(j, count - 1)];
  };
  // r_k = x_ref,k - x_c (eq. 2.27, deviation coordinates). The yaw offset is wrapped once, at
  // the first step; later steps add the wrapped increments of the target's yaw, so that a
  // target yaw that crosses +-pi over the horizon (atan2 jumps by 2 pi) stays continuous.
  double yaw_prev = target(1).attitude(2);
  double yaw_dev = wrap_angle(yaw_prev - xc_(2));
  for (int k = 1; k <= N; ++k) {
    const AttitudeTarget& t = target(k);
    auto rk = out.r.segment<6>(6 * (k - 1));
    if (k > 1) {
      yaw_dev += wrap_angle(t.attitude(2) - yaw_prev);
      yaw_prev = t.attitude(2);
    }
    // Roll and pitch of the target's thrust axis at the vehicle's own heading: Euler roll and
    // pitch point the thrust relative to the heading, so the target's angles, which are
    // relative to the target's heading, would tilt the thrust the wrong way by the yaw error
    // (by 90 degrees swap roll and pitch). The thrust axis z_d = R(target) e3 is decomposed
    // again about psi_c: z' = Rz(-psi_c) z_d = [cos(phi) sin(theta), -sin(phi), cos(phi)
    // cos(theta)] (eq. 2.3).
    double roll = t.attitude(0), pitch = t.attitude(1);
    if (options_.tilt_at_current_yaw) {
      const double cf = std::cos(roll), sf = std::sin(roll);
      const double ct = std::cos(pitch), st = std::sin(pitch);
      const double dpsi = t.attitude(2) - xc_(2);
      const double cp = std::cos(dpsi), sp = std::sin(dpsi);
      // z_d in the frame of the target heading, rotated by the heading difference.
      const double zx = cf * st, zy = -sf, zz = cf * ct;
      const double zx_c = cp * zx - sp * zy, zy_c = sp * zx + cp * zy;
      pitch = std::atan2(zx_c, zz);
      roll = std::atan2(-zy_c, std::sqrt(zx_c * zx_c + zz * zz));
    }
    rk(0) = roll - xc_(0);
    rk(1) = pitch - xc_(1);
    rk(2) = yaw_dev;
    if (options_.rate_reference)
      rk.tail<3>() = t.body_rates - xc_.tail<3>();
    else
      rk.tail<3>() = -xc_.tail<3>();
  }
  // uref_k: the torque that realizes the target's rates and angular acceleration at t + k dt.
  for (int k = 0; k < N; ++k) {
    if (options_.input_feedforward)
      out.uref.segment<3>(3 * k) = target(k).torque;
    else
      out.uref.segment<3>(3 * k).setZero();
  }
  p.deviation_state_bounds(xc_, out.gx);
  out.gu = gu_;
  return true;
}

}  // namespace epc
