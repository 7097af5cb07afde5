#include "epc/dynamics/discretize.hpp"

#include <cmath>

#include <unsupported/Eigen/MatrixFunctions>

namespace epc {

DiscreteAffineModel discretize(const DynamicsModel& model, ConstVecRef x_nom, ConstVecRef u_nom,
                               double dt) {
  const Index nx = model.nx();
  const Index nu = model.nu();
  if (!(dt > 0.0) || !std::isfinite(dt) || x_nom.size() != nx || u_nom.size() != nu) {
    return DiscreteAffineModel{};
  }

  Mat Ac(nx, nx), Bc(nx, nu);
  Vec f0(nx);
  model.jacobians(x_nom, u_nom, Ac, Bc);
  model.f(x_nom, u_nom, f0);

  // Augmenting the state with the (constant) input and a constant 1 turns the affine ODE
  // xbar' = Ac xbar + Bc u + d into a homogeneous linear one; its flow over dt is exp(M dt), and
  // the first nx rows of that are [A B c] (Van Loan's block exponential). This handles singular
  // Ac (e.g. integrators) without inverting it.
  const Index n = nx + nu + 1;
  Mat M = Mat::Zero(n, n);
  M.topLeftCorner(nx, nx) = Ac * dt;
  M.block(0, nx, nx, nu) = Bc * dt;
  M.block(0, nx + nu, nx, 1) = (f0 - Bc * u_nom) * dt;  // d = f(x_nom, u_nom) - Bc u_nom
  const Mat E = M.exp();

  DiscreteAffineModel out;
  out.A = E.topLeftCorner(nx, nx);
  out.B = E.block(0, nx, nx, nu);
  out.c = E.block(0, nx + nu, nx, 1);
  out.dt = dt;
  return out;
}

Mat zoh_integral(ConstMatRef Ac, double dt) {
  const Index n = Ac.rows();
  if (Ac.cols() != n || n == 0 || !(dt > 0.0) || !std::isfinite(dt)) return Mat();
  // d/ds [Phi(s) Gamma(s)] = [[Ac, I]; [0, 0]] [Phi Gamma; 0 I] with Phi = e^{Ac s} and
  // Gamma(s) = int_0^s e^{Ac t} dt, so the block exponential carries Gamma_d in its upper right
  // block without inverting Ac (the hover Jacobian is singular: integrators).
  Mat M = Mat::Zero(2 * n, 2 * n);
  M.topLeftCorner(n, n) = Ac * dt;
  M.topRightCorner(n, n) = Mat::Identity(n, n) * dt;
  const Mat E = M.exp();
  return E.topRightCorner(n, n);
}

}  // namespace epc
