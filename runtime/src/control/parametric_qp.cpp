#include "epc/control/parametric_qp.hpp"

#include <Eigen/Cholesky>
#include <numeric>

namespace epc {

void ParameterLayout::stack(const MpcParameters& p, VecRef theta, VecRef g) const {
  const int nr = N * nx, nuu = N * nu;
  theta.head(nr) = p.r;
  theta.segment(nr, nx) = p.c;
  theta.segment(nr + nx, nuu) = p.uref;
  g.head(mx) = p.gx;
  g.segment(mx, mu) = p.gu;
}

ParametricQp::ParametricQp(const CondensedMpc& mpc) {
  vars_.resize(static_cast<std::size_t>(mpc.n()));
  rows_.resize(static_cast<std::size_t>(mpc.m()));
  std::iota(vars_.begin(), vars_.end(), 0);
  std::iota(rows_.begin(), rows_.end(), 0);
  finish(mpc);
}

ParametricQp::ParametricQp(const CondensedMpc& mpc, const std::vector<int>& vars,
                           const std::vector<int>& rows)
    : vars_(vars), rows_(rows) {
  finish(mpc);
}

void ParametricQp::finish(const CondensedMpc& mpc) {
  layout_ = ParameterLayout{mpc.nx(), mpc.nu(), mpc.N(), mpc.mx(), mpc.mu()};
  const Index n = static_cast<Index>(vars_.size()), m = static_cast<Index>(rows_.size());
  nu_first_ = 0;
  for (int v : vars_) nu_first_ += v < mpc.nu() ? 1 : 0;

  H_.resize(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) H_(i, j) = mpc.H()(vars_[i], vars_[j]);
  Gamma_.resize(m, n);
  for (Index i = 0; i < m; ++i)
    for (Index j = 0; j < n; ++j) Gamma_(i, j) = mpc.Gamma()(rows_[i], vars_[j]);

  // Full parameter maps of the block, then the columns it actually reads.
  const int p = layout_.theta_size();
  const int nr = layout_.N * layout_.nx;
  Mat hfull = Mat::Zero(n, p), gfull = Mat::Zero(m, p);
  for (Index i = 0; i < n; ++i) {
    hfull.block(i, 0, 1, nr) = mpc.h_r().row(vars_[i]);
    hfull.block(i, nr, 1, layout_.nx) = mpc.h_c().row(vars_[i]);
    hfull.block(i, nr + layout_.nx, 1, layout_.N * layout_.nu) = mpc.h_u().row(vars_[i]);
  }
  for (Index i = 0; i < m; ++i) gfull.block(i, nr, 1, layout_.nx) = mpc.gamma_c().row(rows_[i]);
  cols_.clear();
  for (int j = 0; j < p; ++j)
    if (hfull.col(j).cwiseAbs().maxCoeff() > 0.0 ||
        (m > 0 && gfull.col(j).cwiseAbs().maxCoeff() > 0.0))
      cols_.push_back(j);
  const Index nc = static_cast<Index>(cols_.size());
  Htheta_.resize(n, nc);
  Gtheta_.resize(m, nc);
  for (Index j = 0; j < nc; ++j) {
    Htheta_.col(j) = hfull.col(cols_[j]);
    Gtheta_.col(j) = gfull.col(cols_[j]);
  }

  gamma_row_ptr_.assign(1, 0);
  gamma_col_.clear();
  gamma_val_.clear();
  for (Index i = 0; i < m; ++i) {
    for (Index j = 0; j < n; ++j)
      if (Gamma_(i, j) != 0.0) {
        gamma_col_.push_back(static_cast<int>(j));
        gamma_val_.push_back(Gamma_(i, j));
      }
    gamma_row_ptr_.push_back(static_cast<int>(gamma_col_.size()));
  }
  gtheta_cols_.clear();
  for (Index j = 0; j < nc; ++j)
    if (m > 0 && Gtheta_.col(j).cwiseAbs().maxCoeff() > 0.0)
      gtheta_cols_.push_back(static_cast<int>(j));
  Gtheta_nz_.resize(m, static_cast<Index>(gtheta_cols_.size()));
  for (std::size_t j = 0; j < gtheta_cols_.size(); ++j)
    Gtheta_nz_.col(static_cast<Index>(j)) = Gtheta_.col(gtheta_cols_[j]);

  const Eigen::LLT<Mat> llt(H_);
  Hinv_ = llt.solve(Mat::Identity(n, n));
  Hinv_ = 0.5 * (Hinv_ + Hinv_.transpose()).eval();
  W_ = llt.solve(Gamma_.transpose());
  G_ = Gamma_ * W_;
  G_ = 0.5 * (G_ + G_.transpose()).eval();
  K_ = -(Hinv_ * Htheta_);
}

// The per-query kernels below are plain loops over raw arrays: the blocks are small (tens
// of rows and columns), where Eigen's general kernels spend more on dispatch than on the
// arithmetic. GCC vectorizes the inner loops.
void ParametricQp::gather(ConstVecRef theta, ConstVecRef g, LawWorkspace& ws) const {
  const double* th = theta.data();
  double* tb = ws.theta_b.data();
  const std::size_t nc = cols_.size();
  for (std::size_t j = 0; j < nc; ++j) tb[j] = th[cols_[j]];
  const double* gg = g.data();
  double* gam = ws.gamma.data();
  const std::size_t m = rows_.size();
  for (std::size_t i = 0; i < m; ++i) gam[i] = gg[rows_[i]];
  const double* col = Gtheta_nz_.data();
  for (std::size_t j = 0; j < gtheta_cols_.size(); ++j, col += m) {
    const double t = tb[gtheta_cols_[j]];
    for (std::size_t i = 0; i < m; ++i) gam[i] += t * col[i];
  }
}

void ParametricQp::unconstrained(LawWorkspace& ws) const {
  const Index n = K_.rows(), nc = K_.cols();
  double* __restrict u = ws.U_unc.data();
  const double* __restrict tb = ws.theta_b.data();
  for (Index i = 0; i < n; ++i) u[i] = 0.0;
  const double* __restrict col = K_.data();
  for (Index j = 0; j < nc; ++j, col += n) {
    const double t = tb[j];
    for (Index i = 0; i < n; ++i) u[i] += t * col[i];
  }
  const std::size_t m = rows_.size();
  const double* gam = ws.gamma.data();
  double* s = ws.s.data();
  const int* ptr = gamma_row_ptr_.data();
  const int* ci = gamma_col_.data();
  const double* val = gamma_val_.data();
  for (std::size_t i = 0; i < m; ++i) {
    double acc = -gam[i];
    for (int k = ptr[i]; k < ptr[i + 1]; ++k) acc += val[k] * u[ci[k]];
    s[i] = acc;
  }
}

void ParametricQp::prepare(const MpcParameters& p, LawWorkspace& ws) const {
  layout_.stack(p, ws.theta, ws.g);
  gather(ws.theta, ws.g, ws);
  unconstrained(ws);
}

void ParametricQp::linear_term(const LawWorkspace& ws, VecRef h) const {
  h.noalias() = Htheta_ * ws.theta_b;
}

LawWorkspace::LawWorkspace(const ParametricQp& qp)
    : theta(qp.layout().theta_size()),
      g(qp.layout().bound_size()),
      theta_b(static_cast<Index>(qp.theta_columns().size())),
      U_unc(qp.n()),
      gamma(qp.m()),
      s(qp.m()),
      v(qp.m()),
      lambda(qp.n()),
      s_a(qp.n()),
      U(qp.n()),
      scratch(qp.n(), qp.n() + qp.m() + 2),
      active_mask(static_cast<std::size_t>(qp.m()), 0) {}

}  // namespace epc
