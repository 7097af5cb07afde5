#include "epc/control/parameter_prediction.hpp"

#include <algorithm>

namespace epc {
namespace {

// The parameters about the estimate moved by `d` (nx), the reference and the input references
// advanced by `f` (in [0, 1]) prediction steps, into `next`.
void move_parameters(const MpcProblem& problem, const MpcParameters& p, ConstVecRef d, double f,
                     MpcParameters& next) {
  const int nx = problem.nx, nu = problem.nu, N = problem.N;
  for (int k = 0; k < N; ++k) {
    const auto rk = p.r.segment(k * nx, nx);
    if (k + 1 < N)
      next.r.segment(k * nx, nx) = (1.0 - f) * rk + f * p.r.segment((k + 1) * nx, nx) - d;
    else if (N >= 2)  // the reference continued linearly past the horizon
      next.r.segment(k * nx, nx) = (1.0 + f) * rk - f * p.r.segment((k - 1) * nx, nx) - d;
    else
      next.r.segment(k * nx, nx) = rk - d;
    const int k1 = std::min(k + 1, N - 1);
    next.uref.segment(k * nu, nu) =
        (1.0 - f) * p.uref.segment(k * nu, nu) + f * p.uref.segment(k1 * nu, nu);
  }
  Index o = 0;
  for (int k = 0; k < N; ++k) {
    const Index rows = problem.Gx[static_cast<std::size_t>(k)].rows();
    next.gx.segment(o, rows) = p.gx.segment(o, rows);
    next.gx.segment(o, rows).noalias() -= problem.Gx[static_cast<std::size_t>(k)] * d;
    o += rows;
  }
  next.gu = p.gu;
  next.c = p.c - d;  // c' = c + (A - I) d
  next.c.noalias() += problem.A * d;
}

}  // namespace

void predict_next_parameters(const MpcProblem& problem, const MpcParameters& p, ConstVecRef u0,
                             double fraction, VecRef x1, MpcParameters& next) {
  x1.noalias() = problem.B * u0;  // x_1 = B u_0 + c, of which the fraction
  x1 += p.c;
  x1 *= fraction;
  move_parameters(problem, p, x1, fraction, next);
}

void perturb_parameters(const MpcProblem& problem, const MpcParameters& p, ConstVecRef delta,
                        MpcParameters& next) {
  move_parameters(problem, p, delta, 0.0, next);
}

}  // namespace epc
