#include "epc/control/affine_law.hpp"

#include <Eigen/Cholesky>
#include <algorithm>

namespace epc {
namespace {

// (Gamma_a H^-1 Gamma_a')^-1 = G_aa^-1 through a Cholesky factor; fails when G_aa is not
// numerically positive definite, i.e. the rows are (nearly) linearly dependent.
bool invert_gaa(const ParametricQp& qp, const std::vector<int>& active, Mat& out) {
  const Index na = static_cast<Index>(active.size());
  if (na == 0) {
    out.resize(0, 0);
    return true;
  }
  Mat Gaa(na, na);
  for (Index i = 0; i < na; ++i)
    for (Index j = 0; j < na; ++j) Gaa(i, j) = qp.G()(active[i], active[j]);
  const Eigen::LLT<Mat> llt(Gaa);
  if (llt.info() != Eigen::Success) return false;
  const double dmax = Gaa.diagonal().maxCoeff();
  const double lmin = Mat(llt.matrixL()).diagonal().minCoeff();
  if (!(lmin * lmin > 1e-13 * dmax)) return false;
  out = llt.solve(Mat::Identity(na, na));
  out = 0.5 * (out + out.transpose()).eval();
  return true;
}

// Dual check on ws.lambda.head(na); false at the first multiplier below -tol (or NaN).
bool dual_ok(Index na, const KktTolerances& tol, const LawWorkspace& ws, LawCheck& out) {
  for (Index i = 0; i < na; ++i) {
    out.worst = std::max(out.worst, -ws.lambda(i));
    if (!(ws.lambda(i) >= -tol.dual)) return false;
  }
  return true;
}

// Primal check of ws.v (= Gamma U - gamma) on the rows outside `active`.
void primal_check(IndexSpan active, const KktTolerances& tol, LawWorkspace& ws, LawCheck& out) {
  for (int r : active) ws.active_mask[static_cast<std::size_t>(r)] = 1;
  out.applies = true;
  const Index m = ws.v.size();
  for (Index i = 0; i < m; ++i) {
    if (ws.active_mask[static_cast<std::size_t>(i)]) continue;
    out.worst = std::max(out.worst, ws.v(i));
    if (!(ws.v(i) <= tol.primal)) {
      out.applies = false;
      break;
    }
  }
  for (int r : active) ws.active_mask[static_cast<std::size_t>(r)] = 0;
}

IndexSpan span_of(const std::vector<int>& v) {
  return IndexSpan{v.data(), static_cast<int>(v.size())};
}

}  // namespace

bool valid_active_set(const ParametricQp& qp, IndexSpan active) {
  if (active.size > qp.n() || active.size < 0) return false;
  std::vector<char> seen(static_cast<std::size_t>(qp.m()), 0);
  for (int r : active) {
    if (r < 0 || r >= qp.m() || seen[static_cast<std::size_t>(r)]) return false;
    seen[static_cast<std::size_t>(r)] = 1;
  }
  return true;
}

bool CompactLaw::build(const ParametricQp& qp, const std::vector<int>& active) {
  if (!valid_active_set(qp, span_of(active))) return false;
  Mat M;
  if (!invert_gaa(qp, active, M)) return false;
  active_ = active;
  M_ = std::move(M);
  return true;
}

namespace {

// Rows [0, R) of the plan U = U_unc - sum_j lambda_j W_{:,a_j}, the R entries held in
// registers over all active columns; each entry subtracts the columns in order j = 0, 1, ...
// (the operations of a column-by-column update, so the same bits).
template <int R>
void plan_panel(const double* __restrict uu, const double* __restrict W, Index ldw,
                const int* __restrict active, const double* __restrict lam, int na,
                double* __restrict U) {
  double acc[R];
  for (int r = 0; r < R; ++r) acc[r] = uu[r];
  for (int j = 0; j < na; ++j) {
    const double t = lam[j];
    const double* __restrict col = W + static_cast<Index>(active[j]) * ldw;
    for (int r = 0; r < R; ++r) acc[r] -= t * col[r];
  }
  for (int r = 0; r < R; ++r) U[r] = acc[r];
}

// U = U_unc - W_a lambda_a (n), in panels of up to 12 rows.
void plan_update(const double* uu, const double* W, Index n, const int* active, const double* lam,
                 int na, double* U) {
  for (Index r0 = 0; r0 < n; r0 += 12) {
    const double* u = uu + r0;
    const double* w = W + r0;
    double* out = U + r0;
    switch (std::min<Index>(12, n - r0)) {
      case 1:
        plan_panel<1>(u, w, n, active, lam, na, out);
        break;
      case 2:
        plan_panel<2>(u, w, n, active, lam, na, out);
        break;
      case 3:
        plan_panel<3>(u, w, n, active, lam, na, out);
        break;
      case 4:
        plan_panel<4>(u, w, n, active, lam, na, out);
        break;
      case 5:
        plan_panel<5>(u, w, n, active, lam, na, out);
        break;
      case 6:
        plan_panel<6>(u, w, n, active, lam, na, out);
        break;
      case 7:
        plan_panel<7>(u, w, n, active, lam, na, out);
        break;
      case 8:
        plan_panel<8>(u, w, n, active, lam, na, out);
        break;
      case 9:
        plan_panel<9>(u, w, n, active, lam, na, out);
        break;
      case 10:
        plan_panel<10>(u, w, n, active, lam, na, out);
        break;
      case 11:
        plan_panel<11>(u, w, n, active, lam, na, out);
        break;
      default:
        plan_panel<12>(u, w, n, active, lam, na, out);
        break;
    }
  }
}

// Rows [0, R) of lambda_a = M_a s_a: lambda_i = 0 + s_0 M(i,0) + s_1 M(i,1) + ... in that order
// (the column loop's operations), the R sums held in registers over all columns.
template <int R>
void multiplier_panel(const double* __restrict M, Index ldm, const double* __restrict sa, int na,
                      double* __restrict lam) {
  double acc[R] = {};
  for (int j = 0; j < na; ++j) {
    const double t = sa[j];
    const double* __restrict col = M + j * ldm;
    for (int r = 0; r < R; ++r) acc[r] += t * col[r];
  }
  for (int r = 0; r < R; ++r) lam[r] = acc[r];
}

// lambda_a (na) = M_a s_a, M_a column-major with leading dimension ldm, in panels of up to 12.
void multiplier_update(const double* M, Index ldm, const double* sa, int na, double* lam) {
  for (int r0 = 0; r0 < na; r0 += 12) {
    const double* m = M + r0;
    double* out = lam + r0;
    switch (std::min(12, na - r0)) {
      case 1:
        multiplier_panel<1>(m, ldm, sa, na, out);
        break;
      case 2:
        multiplier_panel<2>(m, ldm, sa, na, out);
        break;
      case 3:
        multiplier_panel<3>(m, ldm, sa, na, out);
        break;
      case 4:
        multiplier_panel<4>(m, ldm, sa, na, out);
        break;
      case 5:
        multiplier_panel<5>(m, ldm, sa, na, out);
        break;
      case 6:
        multiplier_panel<6>(m, ldm, sa, na, out);
        break;
      case 7:
        multiplier_panel<7>(m, ldm, sa, na, out);
        break;
      case 8:
        multiplier_panel<8>(m, ldm, sa, na, out);
        break;
      case 9:
        multiplier_panel<9>(m, ldm, sa, na, out);
        break;
      case 10:
        multiplier_panel<10>(m, ldm, sa, na, out);
        break;
      case 11:
        multiplier_panel<11>(m, ldm, sa, na, out);
        break;
      default:
        multiplier_panel<12>(m, ldm, sa, na, out);
        break;
    }
  }
}

// The compact check (architecture notes, "The query") once the active slacks s_a are in
// ws.s_a: lambda_a = M_a s_a and dual feasibility first (the cheap part, and where most
// wrong candidates fail), then the plan U = U_unc - W_a lambda_a and primal feasibility of
// the inactive rows, Gamma_i U - gamma_i <= tol, row by row with early exit. Evaluating the
// rows on U costs n na + (one sparse row product per representative row), against
// m na + m for v = s - G_a lambda_a, and needs no slack of an inactive row.
LawCheck compact_check_on(const ParametricQp& qp, IndexSpan active, const double* Mc, Index ldm,
                          const KktTolerances& tol, LawWorkspace& ws) {
  LawCheck out;
  out.worst = -1e300;
  const int na = active.size;
  const double* sa = ws.s_a.data();
  double* lam = ws.lambda.data();
  // lambda_a = M_a s_a, then dual feasibility (NaN fails the comparison).
  multiplier_update(Mc, ldm, sa, na, lam);
  for (int i = 0; i < na; ++i) {
    out.worst = std::max(out.worst, -lam[i]);
    if (!(lam[i] >= -tol.dual)) return out;
  }
  // U = U_unc - W_a lambda_a (the plan; its head is the command).
  plan_update(ws.U_unc.data(), qp.W().data(), qp.n(), active.data, lam, na, ws.U.data());
  // Active rows hold with equality by construction: not judged as inactive.
  out.applies = qp.primal_feasible(active, tol.primal, ws, out.worst);
  return out;
}

}  // namespace

LawCheck compact_check(const ParametricQp& qp, IndexSpan active, const Eigen::Ref<const Mat>& M,
                       const KktTolerances& tol, LawWorkspace& ws) {
  const double* s = ws.s.data();
  double* sa = ws.s_a.data();
  for (int i = 0; i < active.size; ++i) sa[i] = s[active[i]];
  return compact_check_on(qp, active, M.data(), M.outerStride(), tol, ws);
}

LawCheck compact_check_lazy(const ParametricQp& qp, IndexSpan active, const double* M,
                            const KktTolerances& tol, LawWorkspace& ws) {
  double* sa = ws.s_a.data();
  for (int i = 0; i < active.size; ++i) sa[i] = qp.slack(active[i], ws);
  return compact_check_on(qp, active, M, active.size, tol, ws);
}

void compact_first_input(const ParametricQp& qp, IndexSpan active, const LawWorkspace& ws,
                         VecRef u0) {
  const Index nf = qp.nu_first();
  u0 = ws.U_unc.head(nf);
  for (int i = 0; i < active.size; ++i) u0 -= ws.lambda(i) * qp.W().col(active[i]).head(nf);
}

void compact_plan(const ParametricQp& qp, IndexSpan active, LawWorkspace& ws) {
  ws.U = ws.U_unc;
  for (int i = 0; i < active.size; ++i) ws.U -= ws.lambda(i) * qp.W().col(active[i]);
}

LawCheck CompactLaw::check(const ParametricQp& qp, const KktTolerances& tol,
                           LawWorkspace& ws) const {
  return compact_check(qp, span_of(active_), M_, tol, ws);
}

void CompactLaw::first_input(const ParametricQp& qp, const LawWorkspace& ws, VecRef u0) const {
  compact_first_input(qp, span_of(active_), ws, u0);
}

void CompactLaw::plan(const ParametricQp& qp, LawWorkspace& ws) const {
  compact_plan(qp, span_of(active_), ws);
}

bool EFormLaw::build(const ParametricQp& qp, const std::vector<int>& active) {
  if (!valid_active_set(qp, span_of(active))) return false;
  Mat Minv;
  if (!invert_gaa(qp, active, Minv)) return false;
  const Index na = static_cast<Index>(active.size());
  Mat Ga(na, qp.n());
  for (Index i = 0; i < na; ++i) Ga.row(i) = qp.Gamma().row(active[i]);
  active_ = active;
  E1_ = Ga * qp.Hinv();
  E2_ = -Minv;  // -(E1 Gamma_a')^-1
  E3_ = E1_.transpose() * E2_;
  E4_ = qp.Hinv() + E3_ * E1_;
  E4h_ = -(E4_ * qp.Htheta());
  E3h_ = E3_.transpose() * qp.Htheta();
  return true;
}

LawCheck EFormLaw::check(const ParametricQp& qp, const KktTolerances& tol, LawWorkspace& ws) const {
  LawCheck out;
  out.worst = -1e300;
  const Index na = static_cast<Index>(active_.size());
  for (Index i = 0; i < na; ++i) ws.s_a(i) = ws.gamma(active_[i]);
  // eq. 2.35 (signs derived from eq. 2.32)
  auto lam = ws.lambda.head(na);
  lam.noalias() = E3h_ * ws.theta_b;
  lam.noalias() += E2_ * ws.s_a.head(na);
  if (!dual_ok(na, tol, ws, out)) return out;
  // eq. 2.33
  ws.U.noalias() = E4h_ * ws.theta_b;
  ws.U.noalias() -= E3_ * ws.s_a.head(na);
  ws.v.noalias() = qp.Gamma() * ws.U;
  ws.v -= ws.gamma;
  primal_check(span_of(active_), tol, ws, out);
  return out;
}

LawCheck uncached_check(const ParametricQp& qp, IndexSpan active, const KktTolerances& tol,
                        LawWorkspace& ws) {
  LawCheck out;
  out.worst = -1e300;
  const Index n = qp.n(), na = active.size;
  if (na > n) return out;
  // Scratch columns: [0, na) E1' = H^-1 Gamma_a', [na, 2na) rows 0..na-1: Gamma_a H^-1 Gamma_a'
  // (factored in place), column n+m: h, column n+m+1: temporaries.
  auto E1t = ws.scratch.leftCols(na);
  auto h = ws.scratch.col(qp.n() + qp.m());
  auto tmp = ws.scratch.col(qp.n() + qp.m() + 1);
  for (Index i = 0; i < na; ++i)
    E1t.col(i).noalias() = qp.Hinv() * qp.Gamma().row(active[static_cast<int>(i)]).transpose();
  auto Gaa = ws.scratch.block(0, na, na, na);
  for (Index i = 0; i < na; ++i)
    for (Index j = 0; j < na; ++j)
      Gaa(i, j) = qp.Gamma().row(active[static_cast<int>(i)]).dot(E1t.col(j));
  Eigen::LLT<Eigen::Ref<Mat>> llt(Gaa);
  if (llt.info() != Eigen::Success) return out;
  h.noalias() = qp.Htheta() * ws.theta_b;
  // lambda = E2 (E1 h + gamma_a) = -(Gamma_a H^-1 Gamma_a')^-1 (E1 h + gamma_a)
  auto lam = ws.lambda.head(na);
  for (Index i = 0; i < na; ++i)
    lam(i) = -(E1t.col(i).dot(h) + ws.gamma(active[static_cast<int>(i)]));
  llt.solveInPlace(lam);
  if (!dual_ok(na, tol, ws, out)) return out;
  // U = -H^-1 h - E1' lambda
  tmp.noalias() = qp.Hinv() * h;
  ws.U = -tmp;
  ws.U.noalias() -= E1t * lam;
  ws.v.noalias() = qp.Gamma() * ws.U;
  ws.v -= ws.gamma;
  primal_check(active, tol, ws, out);
  return out;
}

}  // namespace epc
