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
  xmid_ = Vec::Zero(12);
  uff_ = Mat::Zero(4, problem.N + 1);
  xhat_ = Mat::Zero(12, problem.N + 1);
  lin_x_ = Mat::Zero(12, problem.N + 1);
  lin_u_ = Mat::Zero(4, problem.N);
  plan_ = Mat::Zero(4, problem.N);
  plan_x_ = Mat::Zero(12, problem.N + 1);
  offsets_ = Mat::Zero(12, problem.N);
  if (valid_) {
    a12_ = problem.A;
    b12_ = problem.B;
  }
}

// The states the last QP predicted for its plan, in absolute aligned coordinates: the one-c
// prediction x'_{k+1} = A x'_k + B u_k + c plus the fold's offsets e_{k+1}, about x_c.
void FullStateParameters::set_plan(const double* plan, int size, double age) {
  const int N = problem_->N;
  plan_valid_ = false;
  if (!folded_ || plan == nullptr || size < 4 * N || !(age > 0.0) || !(age < N * problem_->dt))
    return;
  for (int k = 0; k < N; ++k)
    for (int i = 0; i < 4; ++i) plan_(i, k) = plan[4 * k + i];
  if (!plan_.allFinite()) return;
  // Relaxed towards the last path (see kPlanRelaxation): path' = path + beta (predicted - path),
  // and the same for the inputs.
  const double beta = kPlanRelaxation;
  const Mat& path = last_path();
  Vec12 xp = Vec12::Zero();
  plan_x_.col(0) = xc_;
  for (int k = 0; k < N; ++k) {
    // Fixed size: the aliased product's temporary is on the stack.
    xp = a12_ * xp + b12_ * plan_.col(k) + c0_;
    plan_x_.col(k + 1) = path.col(k + 1) + beta * (xc_ + xp + offsets_.col(k) - path.col(k + 1));
  }
  for (int k = 0; k < N; ++k) plan_.col(k) = lin_u_.col(k) + beta * (plan_.col(k) - lin_u_.col(k));
  plan_psi0_ = psi0_;
  plan_age_ = age;
  plan_valid_ = true;
}

// The last plan's predicted path `age` later, in this tick's aligned frame: the states at
// t_k + age, linearly interpolated between the predicted steps (held at the horizon's end) and
// rotated by the change of the frame's yaw (wrapped: the estimate's yaw may cross +-pi between
// the ticks); the inputs averaged over each new step.
void FullStateParameters::plan_path() {
  const int N = problem_->N;
  const double dt = problem_->dt;
  const double dpsi = wrap_angle(plan_psi0_ - psi0_);
  const double c = std::cos(dpsi), s = std::sin(dpsi);
  lin_x_.col(0) = xc_;
  Vec12 x;
  for (int k = 1; k <= N; ++k) {
    const double steps = k + plan_age_ / dt;
    int j = static_cast<int>(std::floor(steps));
    double a = steps - j;
    if (j >= N) {
      j = N - 1;
      a = 1.0;
    }
    x = (1.0 - a) * plan_x_.col(j) + a * plan_x_.col(j + 1);
    const double px = x(0), py = x(1), vx = x(3), vy = x(4);
    x(0) = c * px - s * py;
    x(1) = s * px + c * py;
    x(3) = c * vx - s * vy;
    x(4) = s * vx + c * vy;
    x(8) += dpsi;
    lin_x_.col(k) = x;
  }
  // The input over step k: the plan's inputs averaged over [t_k, t_k + dt] + age (held at the
  // horizon's end), the input the path's step k was predicted with.
  for (int k = 0; k < N; ++k) {
    const double start = k + plan_age_ / dt;
    int j = static_cast<int>(std::floor(start));
    const double a = start - j;
    const int j1 = std::min(N - 1, j + 1);
    j = std::min(N - 1, j);
    lin_u_.col(k) = (1.0 - a) * plan_.col(j) + a * plan_.col(j1);
  }
}

void FullStateParameters::form(ConstVecRef x, const StateReference* refs,
                               const FeedforwardSwitch& feedforward, MpcParameters& out) {
  const MpcProblem& p = *problem_;
  const int N = p.N;
  const double psi0 = x(8);
  psi0_ = psi0;
  folded_ = false;
  used_plan_ = false;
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
  // The tilt references are taken at the vehicle's own heading: the flat output is evaluated
  // with the reference's yaw shifted by the current yaw error (its rates unchanged). What the
  // position needs is the thrust direction; decomposed at the reference's heading, roll and
  // pitch would point it wrong by the yaw error, which the hover Jacobian (no yaw-to-
  // acceleration coupling) cannot see. The yaw error is real on aggressive paths: keeping the
  // heading while rolling and pitching fast asks for more yaw torque than a multirotor has
  // (on the 4 m / 1.5 s polynomial the yaw drifts 0.4 rad under the 0.3 N m bound).
  // Relative to psi0, the shifted heading starts at 0 on step 1: yaw_k - yaw_1.
  const double heading_shift = -(refs[1].flat.yaw + yaw_offset);
  Feedforward ff;
  FlatOutput flat;
  for (int k = 0; k <= N; ++k) {
    const StateReference& ref = refs[k];
    flat = ref.flat;
    const double heading = ref.flat.yaw + yaw_offset + heading_shift;  // aligned frame
    flat.yaw = heading + psi0;                                         // world frame
    if (feedforward.state || feedforward.input) flat_feedforward(vehicle_, flat, ff);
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
      xhat_.col(k) = xr_;
      xr_ -= xc_;
      out.r.segment(static_cast<Index>(k - 1) * 12, 12) = xr_;
      xhat_(8, k) = heading;  // the heading the tilt reference was decomposed at
    }
    if (feedforward.state || feedforward.input) {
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
  if (feedforward.state) {
    // Along the last plan's predicted path when there is one, else along the reference.
    used_plan_ = plan_valid_;
    if (used_plan_) {
      plan_path();
    } else {
      for (int k = 0; k < N; ++k) lin_u_.col(k) = 0.5 * (uff_.col(k) + uff_.col(k + 1));
    }
    fold_residual(feedforward.thrust_limit, out);
  }
  plan_valid_ = false;  // a plan serves one tick
  out.gu = gu_;
}

// The residual along a path. One c holds over the whole horizon, but the prediction leaves
// x_c: on an aggressive reference the attitude changes by most of a radian within the 0.6 s
// horizon, and the hover Jacobian about x_c then predicts a horizontal acceleration
// g (theta - theta_c) + g tan(theta_c) where the vehicle gets g tan(theta). Linearizing step k
// about a point (x^_k, u^_k) of the path instead gives the time-varying offset
// c_k = Gamma (f(x^, u^_k) - Ac (x^ - x_c) - Bc u^_k) at the step's midpoint
// x^ = (x^_k + x^_{k+1}) / 2, with which the model reproduces that path step by step (to second
// order in dt) when the MPC flies it. The path is the reference, or better the last plan's
// predicted path (set_plan): the reference is where the vehicle should be, the plan where it
// is going, and on a path the vehicle cannot follow exactly (the yaw torque runs out while it
// rolls and pitches at a radian, and a yaw error turns the horizontal thrust) the hover
// Jacobian predicts the plan's small change from one tick to the next far better than the
// vehicle's distance from the reference. The QP has one c, so the rest, dc_k = c_k - c_0, is
// folded into the stacked parameters, exactly: with e_1 = 0, e_{k+1} = A e_k + dc_k, the
// predicted state is x_k = (the one-c prediction) + e_k, so the cost |x_k - r_k|_Q is
// |x_k' - (r_k - e_k)|_Q and the bound Gx x_k <= g is Gx x_k' <= g - Gx e_k. The same QP, the
// same database; only r and gx change.
void FullStateParameters::fold_residual(double thrust_limit, MpcParameters& out) {
  const MpcProblem& p = *problem_;
  // With Gamma Ac = A - I and Gamma Bc = B (the problem's exact hold),
  // c_k = Gamma f(m_k, u_k) - (A - I)(m_k - x_c) - B u_k, m_k the step's midpoint.
  const Vec12 c0 = out.c;
  c0_ = c0;
  folded_ = true;
  const Mat& path = last_path();
  Vec12 e = Vec12::Zero();  // e_1: the first step is the one-c model's
  bool flyable = true;
  Index o = 0;
  for (int k = 0; k < p.N; ++k) {
    // e is e_{k+1}, the offset of x_{k+1}.
    offsets_.col(k) = e;
    out.r.segment(static_cast<Index>(k) * 12, 12) -= e;
    const Index rk = p.Gx[k].rows();
    out.gx.segment(o, rk).noalias() -= p.Gx[k] * e;
    o += rk;
    if (k + 1 == p.N) break;
    // Step k + 1: the input held over it, in vertical-thrust terms, and its midpoint on the
    // path. Linearized there (midpoint rule) the residual is second order in dt; taken at
    // the step's start it would be first order, a centimetre over the horizon on a 0.9 rad
    // circle.
    const int s = k + 1;
    const Vec4 u = lin_u_.col(s);
    xmid_ = 0.5 * (path.col(s) + path.col(s + 1));
    // The true thrust the vertical thrust means at the midpoint's attitude. Beyond the rotors
    // the vehicle will not be on the path: linearizing about it would plan on thrust there
    // is not (on the 3.3 g path of section 3.3.1, 130 N of 78 N, and the altitude is lost), so
    // the offsets stop at the first step that asks for more.
    u_true_ = u;
    u_true_(0) /= std::max(kMinVerticalShare, std::cos(xmid_(6)) * std::cos(xmid_(7)));
    flyable = flyable && u_true_(0) <= thrust_limit;
    Vec12 dc = Vec12::Zero();
    if (flyable) {
      model_.f(xmid_, u_true_, xdot_);
      const Vec12 m = xmid_ - xc_;
      dc.noalias() = gamma_ * xdot_;
      dc.noalias() -= a12_ * m;
      dc += m;
      dc.noalias() -= b12_ * u;
      dc -= c0;
    }
    e = a12_ * e + dc;
  }
}

}  // namespace epc
