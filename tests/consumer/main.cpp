// Consumes the installed runtime: condenses a small MPC problem, solves it, builds the
// affine law of the optimal active set and checks that the law reproduces the optimum.
#include <cstdio>

#include "epc/control/affine_law.hpp"
#include "epc/dynamics/discretize.hpp"
#include "epc/dynamics/outer_loop.hpp"
#include "epc/qp/dual_active_set.hpp"

int main() {
  const epc::OuterLoopModel model;
  const epc::Vec x0 = epc::Vec::Zero(6);
  const epc::DiscreteAffineModel d = epc::discretize(model, x0, model.hover_input(), 0.1);
  epc::MpcProblem p = epc::MpcProblem::create(d.A, d.B, 10, 0.1);
  epc::Vec q(6);
  q << 10, 10, 10, 1, 1, 1;
  p.set_weights(q.asDiagonal().toDenseMatrix(), 0.1 * epc::Mat::Identity(3, 3));
  for (int i = 0; i < 3; ++i) p.add_input_box(i, -2.0, 2.0);
  if (!p.validate().empty()) return 1;
  const epc::CondensedMpc mpc(p);
  const epc::ParametricQp qp(mpc);
  epc::MpcParameters th = epc::MpcParameters::nominal(p);
  for (int k = 0; k < 10; ++k) th.r(6 * k) = 3.0;  // 3 m step in x: saturates the input
  epc::Vec h(qp.n()), gamma(qp.m());
  mpc.linear_term(th, h);
  mpc.bounds(th, gamma);
  epc::DualActiveSetQp solver(qp.n(), qp.m());
  if (!solver.setup(mpc.H(), mpc.Gamma())) return 2;
  if (solver.solve(h, gamma) != epc::QpStatus::kOptimal) return 3;
  epc::CompactLaw law;
  const epc::IndexSpan a = solver.active_set();
  if (!law.build(qp, std::vector<int>(a.begin(), a.end()))) return 4;
  epc::LawWorkspace ws(qp);
  qp.prepare(th, ws);
  if (!law.check(qp, epc::KktTolerances{}, ws).applies) return 5;
  epc::Vec u0(3);
  law.first_input(qp, ws, u0);
  if ((u0 - solver.solution().head(3)).norm() > 1e-9 || a.size == 0) return 6;
  std::printf("epc consumer: u0 = [%.6f %.6f %.6f], %d active rows\n", u0(0), u0(1), u0(2), a.size);
  return 0;
}
