#include "epc/control/affine_law.hpp"

#include <Eigen/Cholesky>
#include <algorithm>

namespace epc {
namespace {

bool valid_set(const std::vector<int>& active, int m, int n) {
  if (static_cast<int>(active.size()) > n) return false;
  for (std::size_t i = 0; i < active.size(); ++i) {
    if (active[i] < 0 || active[i] >= m) return false;
    if (i > 0 && active[i] <= active[i - 1]) return false;
  }
  return true;
}

// (Gamma_a H^-1 Gamma_a')^-1 = G_aa^-1 through a Cholesky factor; fails when G_aa is not
// numerically positive definite, i.e. the rows are (nearly) linearly dependent.
bool invert_gaa(const ParametricQp& qp, const std::vector<int>& active, Mat& out) {
  const Index na = static_cast<Index>(active.size());
  Mat Gaa(na, na);
  for (Index i = 0; i < na; ++i)
    for (Index j = 0; j < na; ++j) Gaa(i, j) = qp.G()(active[i], active[j]);
  if (na == 0) {
    out.resize(0, 0);
    return true;
  }
  const Eigen::LLT<Mat> llt(Gaa);
  if (llt.info() != Eigen::Success) return false;
  const double dmax = Gaa.diagonal().maxCoeff();
  const double lmin = llt.matrixL().toDenseMatrix().diagonal().minCoeff();
  if (!(lmin * lmin > 1e-13 * dmax)) return false;
  out = llt.solve(Mat::Identity(na, na));
  out = 0.5 * (out + out.transpose()).eval();
  return true;
}

// Primal check shared by both forms: v = Gamma U - gamma, evaluated on the inactive rows.
template <typename RowValue>
void primal_check(int m, const std::vector<char>& mask, const KktTolerances& tol, RowValue value,
                  LawCheck& out) {
  for (int i = 0; i < m; ++i) {
    if (mask[static_cast<std::size_t>(i)]) continue;
    const double vi = value(i);
    out.worst = std::max(out.worst, vi);
    if (!(vi <= tol.primal)) {
      out.applies = false;
      return;
    }
  }
}

}  // namespace

bool CompactLaw::build(const ParametricQp& qp, const std::vector<int>& active) {
  if (!valid_set(active, qp.m(), qp.n())) return false;
  Mat M;
  if (!invert_gaa(qp, active, M)) return false;
  active_ = active;
  M_ = std::move(M);
  return true;
}

LawCheck CompactLaw::check(const ParametricQp& qp, const KktTolerances& tol,
                           LawWorkspace& ws) const {
  LawCheck out;
  out.worst = -1e300;
  const Index na = static_cast<Index>(active_.size());
  for (Index i = 0; i < na; ++i) ws.s_a(i) = ws.s(active_[i]);
  auto lam = ws.lambda.head(na);
  lam.noalias() = M_ * ws.s_a.head(na);
  for (Index i = 0; i < na; ++i) {
    out.worst = std::max(out.worst, -lam(i));
    if (!(lam(i) >= -tol.dual)) return out;  // also rejects NaN
  }
  // v = s - G_a lambda_a is Gamma U - gamma for U = U_unc - W_a lambda_a.
  ws.v = ws.s;
  for (Index i = 0; i < na; ++i) ws.v -= lam(i) * qp.G().col(active_[i]);
  for (int r : active_) ws.active_mask[static_cast<std::size_t>(r)] = 1;
  out.applies = true;
  primal_check(
      qp.m(), ws.active_mask, tol, [&](int i) { return ws.v(i); }, out);
  for (int r : active_) ws.active_mask[static_cast<std::size_t>(r)] = 0;
  return out;
}

void CompactLaw::first_input(const ParametricQp& qp, const LawWorkspace& ws, VecRef u0) const {
  const int nu = qp.nu();
  u0 = ws.U_unc.head(nu);
  for (std::size_t i = 0; i < active_.size(); ++i)
    u0 -= ws.lambda(static_cast<Index>(i)) * qp.W().col(active_[i]).head(nu);
}

void CompactLaw::plan(const ParametricQp& qp, LawWorkspace& ws) const {
  ws.U = ws.U_unc;
  for (std::size_t i = 0; i < active_.size(); ++i)
    ws.U -= ws.lambda(static_cast<Index>(i)) * qp.W().col(active_[i]);
}

bool EFormLaw::build(const ParametricQp& qp, const std::vector<int>& active) {
  if (!valid_set(active, qp.m(), qp.n())) return false;
  const CondensedMpc& mpc = qp.mpc();
  const Index na = static_cast<Index>(active.size());
  Mat Ga(na, qp.n());
  for (Index i = 0; i < na; ++i) Ga.row(i) = mpc.Gamma().row(active[i]);
  Mat Minv;
  if (!invert_gaa(qp, active, Minv)) return false;
  active_ = active;
  E1_ = Ga * qp.Hinv();
  E2_ = -Minv;  // -(E1 Gamma_a')^-1
  E3_ = E1_.transpose() * E2_;
  E4_ = qp.Hinv() + E3_ * E1_;
  const Mat BtQ = mpc.Bbar().transpose() * mpc.Qbar();
  E5_ = E4_ * BtQ;
  E6_ = E3_.transpose() * BtQ;
  E4R_ = E4_ * mpc.Rbar();
  E3tR_ = E3_.transpose() * mpc.Rbar();
  return true;
}

LawCheck EFormLaw::check(const ParametricQp& qp, const MpcParameters& p, const KktTolerances& tol,
                         LawWorkspace& ws) const {
  const CondensedMpc& mpc = qp.mpc();
  LawCheck out;
  out.worst = -1e300;
  const Index na = static_cast<Index>(active_.size());
  ws.cbar.noalias() = mpc.Cbar() * p.c;
  mpc.bounds(p, ws.gamma);  // gamma = [gx - Gxbar cbar; gu]
  for (Index i = 0; i < na; ++i) ws.s_a(i) = ws.gamma(active_[i]);
  auto ga = ws.s_a.head(na);
  // eq. 2.35 (corrected signs)
  auto lam = ws.lambda.head(na);
  lam.noalias() = E6_ * ws.cbar;
  lam.noalias() -= E6_ * p.r;
  lam.noalias() -= E3tR_ * p.uref;
  lam.noalias() += E2_ * ga;
  for (Index i = 0; i < na; ++i) {
    out.worst = std::max(out.worst, -lam(i));
    if (!(lam(i) >= -tol.dual)) return out;
  }
  // eq. 2.33
  ws.U.noalias() = E5_ * p.r;
  ws.U.noalias() -= E5_ * ws.cbar;
  ws.U.noalias() += E4R_ * p.uref;
  ws.U.noalias() -= E3_ * ga;
  ws.v.noalias() = mpc.Gamma() * ws.U;
  ws.v -= ws.gamma;
  for (int r : active_) ws.active_mask[static_cast<std::size_t>(r)] = 1;
  out.applies = true;
  primal_check(
      qp.m(), ws.active_mask, tol, [&](int i) { return ws.v(i); }, out);
  for (int r : active_) ws.active_mask[static_cast<std::size_t>(r)] = 0;
  return out;
}

}  // namespace epc
