#include "epc/dynamics/integrate.hpp"

namespace epc {

RungeKuttaWorkspace::RungeKuttaWorkspace(int nx)
    : k1(Vec::Zero(nx)),
      k2(Vec::Zero(nx)),
      k3(Vec::Zero(nx)),
      k4(Vec::Zero(nx)),
      tmp(Vec::Zero(nx)) {}

void rk4_step(const DynamicsModel& model, ConstVecRef x, ConstVecRef u, double dt, int substeps,
              VecRef x_next, RungeKuttaWorkspace& work) {
  const int nx = model.nx();
  if (work.k1.size() != nx || work.k2.size() != nx || work.k3.size() != nx ||
      work.k4.size() != nx || work.tmp.size() != nx) {
    work = RungeKuttaWorkspace(nx);
  }
  const int n = substeps < 1 ? 1 : substeps;
  const double h = dt / n;
  // x is read only here, so x_next may share its storage.
  x_next = x;
  for (int i = 0; i < n; ++i) {
    model.f(x_next, u, work.k1);
    work.tmp = x_next + (0.5 * h) * work.k1;
    model.f(work.tmp, u, work.k2);
    work.tmp = x_next + (0.5 * h) * work.k2;
    model.f(work.tmp, u, work.k3);
    work.tmp = x_next + h * work.k3;
    model.f(work.tmp, u, work.k4);
    x_next += (h / 6.0) * (work.k1 + 2.0 * work.k2 + 2.0 * work.k3 + work.k4);
  }
}

Vec rk4_step(const DynamicsModel& model, ConstVecRef x, ConstVecRef u, double dt, int substeps) {
  RungeKuttaWorkspace work(model.nx());
  Vec x_next(model.nx());
  rk4_step(model, x, u, dt, substeps, x_next, work);
  return x_next;
}

}  // namespace epc
