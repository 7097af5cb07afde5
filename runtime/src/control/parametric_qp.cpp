#include "epc/control/parametric_qp.hpp"

#include <Eigen/Cholesky>
#include <utility>

namespace epc {

ParametricQp::ParametricQp(CondensedMpc condensed) : mpc_(std::move(condensed)) {
  const CondensedMpc& mpc = mpc_;
  const Eigen::LLT<Mat> llt(mpc.H());
  Hinv_ = llt.solve(Mat::Identity(mpc.n(), mpc.n()));
  Hinv_ = 0.5 * (Hinv_ + Hinv_.transpose()).eval();
  W_ = llt.solve(mpc.Gamma().transpose());
  G_ = mpc.Gamma() * W_;
  G_ = 0.5 * (G_ + G_.transpose()).eval();
  Kr_ = -(Hinv_ * mpc.h_r());
  Kc_ = -(Hinv_ * mpc.h_c());
  Ku_ = -(Hinv_ * mpc.h_u());
}

void ParametricQp::unconstrained(const MpcParameters& p, VecRef U_unc, VecRef gamma,
                                 VecRef s) const {
  U_unc.noalias() = Kr_ * p.r;
  U_unc.noalias() += Kc_ * p.c;
  U_unc.noalias() += Ku_ * p.uref;
  mpc_.bounds(p, gamma);
  s.noalias() = mpc_.Gamma() * U_unc;
  s -= gamma;
}

LawWorkspace::LawWorkspace(const ParametricQp& qp)
    : U_unc(qp.n()),
      gamma(qp.m()),
      s(qp.m()),
      v(qp.m()),
      lambda(qp.n()),
      s_a(qp.n()),
      U(qp.n()),
      tmp_n(qp.n()),
      cbar(qp.mpc().N() * qp.mpc().nx()),
      active_mask(static_cast<std::size_t>(qp.m()), 0) {}

}  // namespace epc
