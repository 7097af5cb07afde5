#include "epc/mpc/condensed.hpp"

namespace epc {

MpcParameters MpcParameters::nominal(const MpcProblem& problem) {
  MpcParameters p;
  p.r = Vec::Zero(problem.N * problem.nx);
  p.c = Vec::Zero(problem.nx);
  p.uref = Vec::Zero(problem.N * problem.nu);
  p.gx = problem.stacked_gx();
  p.gu = problem.stacked_gu();
  return p;
}

CondensedMpc::CondensedMpc(const MpcProblem& problem)
    : nx_(problem.nx),
      nu_(problem.nu),
      N_(problem.N),
      mx_(problem.state_constraint_count()),
      mu_(problem.input_constraint_count()) {
  const int nX = N_ * nx_;
  const int n = N_ * nu_;

  // Bbar (eq. 2.28): block (i, j) = A^{i-j} B for j <= i.
  Bbar_ = Mat::Zero(nX, n);
  Cbar_ = Mat::Zero(nX, nx_);
  std::vector<Mat> powers(N_);  // A^0 .. A^{N-1}
  powers[0] = Mat::Identity(nx_, nx_);
  for (int i = 1; i < N_; ++i) powers[i] = problem.A * powers[i - 1];
  for (int i = 0; i < N_; ++i) {
    for (int j = 0; j <= i; ++j)
      Bbar_.block(i * nx_, j * nu_, nx_, nu_) = powers[i - j] * problem.B;
  }
  // Cbar: row block i = sum_{l=0}^{i} A^l, so that x_{i+1} collects c from every step.
  Mat acc = Mat::Zero(nx_, nx_);
  for (int i = 0; i < N_; ++i) {
    acc += powers[i];
    Cbar_.block(i * nx_, 0, nx_, nx_) = acc;
  }

  Qbar_ = Mat::Zero(nX, nX);
  Rbar_ = Mat::Zero(n, n);
  for (int k = 0; k < N_; ++k) {
    Qbar_.block(k * nx_, k * nx_, nx_, nx_) = problem.Q[k];
    Rbar_.block(k * nu_, k * nu_, nu_, nu_) = problem.R[k];
  }

  Gxbar_ = Mat::Zero(mx_, nX);
  Gubar_ = Mat::Zero(mu_, n);
  rows_.reserve(static_cast<std::size_t>(mx_ + mu_));
  int o = 0;
  for (int k = 0; k < N_; ++k) {
    const Index rk = problem.Gx[k].rows();
    Gxbar_.block(o, k * nx_, rk, nx_) = problem.Gx[k];
    for (const ConstraintRow& row : problem.state_rows[k]) rows_.push_back(row);
    o += static_cast<int>(rk);
  }
  o = 0;
  for (int k = 0; k < N_; ++k) {
    const Index rk = problem.Gu[k].rows();
    Gubar_.block(o, k * nu_, rk, nu_) = problem.Gu[k];
    for (const ConstraintRow& row : problem.input_rows[k]) rows_.push_back(row);
    o += static_cast<int>(rk);
  }

  const Mat BtQ = Bbar_.transpose() * Qbar_;
  H_ = BtQ * Bbar_ + Rbar_;
  H_ = 0.5 * (H_ + H_.transpose()).eval();  // exact symmetry for the factorizations
  Gamma_.resize(mx_ + mu_, n);
  Gamma_.topRows(mx_) = Gxbar_ * Bbar_;
  Gamma_.bottomRows(mu_) = Gubar_;

  h_r_ = -BtQ;
  h_c_ = BtQ * Cbar_;
  h_u_ = -Rbar_;
  gamma_c_ = Mat::Zero(mx_ + mu_, nx_);
  gamma_c_.topRows(mx_) = -Gxbar_ * Cbar_;
}

void CondensedMpc::linear_term(const MpcParameters& p, VecRef h) const {
  h.noalias() = h_r_ * p.r;
  h.noalias() += h_c_ * p.c;
  h.noalias() += h_u_ * p.uref;
}

void CondensedMpc::bounds(const MpcParameters& p, VecRef gamma) const {
  gamma.head(mx_) = p.gx;
  gamma.tail(mu_) = p.gu;
  gamma.noalias() += gamma_c_ * p.c;
}

void CondensedMpc::predict(ConstVecRef U, ConstVecRef c, VecRef x) const {
  x.noalias() = Bbar_ * U;
  x.noalias() += Cbar_ * c;
}

double CondensedMpc::cost_constant(const MpcParameters& p) const {
  const Vec e = Cbar_ * p.c - p.r;
  return 0.5 * e.dot(Qbar_ * e) + 0.5 * p.uref.dot(Rbar_ * p.uref);
}

const char* CondensedMpc::check_parameters(const MpcParameters& p) const {
  if (p.r.size() != N_ * nx_) return "reference: expected N*nx entries";
  if (p.c.size() != nx_) return "c: expected nx entries";
  if (p.uref.size() != N_ * nu_) return "uref: expected N*nu entries";
  if (p.gx.size() != mx_) return "gx: expected one bound per state-constraint row";
  if (p.gu.size() != mu_) return "gu: expected one bound per input-constraint row";
  if (!p.r.allFinite()) return "reference: non-finite entry";
  if (!p.c.allFinite()) return "c: non-finite entry";
  if (!p.uref.allFinite()) return "uref: non-finite entry";
  if (!p.gx.allFinite()) return "gx: non-finite entry";
  if (!p.gu.allFinite()) return "gu: non-finite entry";
  return nullptr;
}

}  // namespace epc
