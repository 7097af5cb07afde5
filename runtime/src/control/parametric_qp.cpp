#include "epc/control/parametric_qp.hpp"

#include "control/lanes.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <limits>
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

void ParameterLayout::unstack(ConstVecRef theta, ConstVecRef g, MpcParameters& p) const {
  const int nr = N * nx, nuu = N * nu;
  p.r = theta.head(nr);
  p.c = theta.segment(nr, nx);
  p.uref = theta.segment(nr + nx, nuu);
  p.gx = g.head(mx);
  p.gu = g.segment(mx, mu);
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

  build_lazy_structure();

  const Eigen::LLT<Mat> llt(H_);
  Hinv_ = llt.solve(Mat::Identity(n, n));
  Hinv_ = 0.5 * (Hinv_ + Hinv_.transpose()).eval();
  // A block without constraint rows (an unconstrained problem) has an empty W and G; Eigen's
  // triangular solve would bind a reference to the empty right-hand side's null data.
  if (m > 0)
    W_ = llt.solve(Gamma_.transpose());
  else
    W_.resize(n, 0);
  G_ = Gamma_ * W_;
  G_ = 0.5 * (G_ + G_.transpose()).eval();
  K_ = -(Hinv_ * Htheta_);
  pack_k();
}

void ParametricQp::build_lazy_structure() {
  const Index n = Gamma_.cols(), m = Gamma_.rows(), nc = Gtheta_.cols();
  // Gtheta by rows, on the columns gather() reads, in gather()'s order.
  gt_row_ptr_.assign(1, 0);
  gt_theta_.clear();
  gt_val_.clear();
  for (Index i = 0; i < m; ++i) {
    for (std::size_t j = 0; j < gtheta_cols_.size(); ++j) {
      const double a = Gtheta_nz_(i, static_cast<Index>(j));
      if (a == 0.0) continue;
      gt_theta_.push_back(cols_[static_cast<std::size_t>(gtheta_cols_[j])]);
      gt_val_.push_back(a);
    }
    gt_row_ptr_.push_back(static_cast<int>(gt_theta_.size()));
  }
  // Mirror pairs: exact negation of both the Gamma row and the Gtheta row.
  mirror_row_.assign(static_cast<std::size_t>(m), -1);
  for (Index i = 0; i < m; ++i) {
    if (mirror_row_[static_cast<std::size_t>(i)] >= 0) continue;
    for (Index q = i + 1; q < m; ++q) {
      if (mirror_row_[static_cast<std::size_t>(q)] >= 0) continue;
      bool neg = true;
      for (Index j = 0; j < n && neg; ++j) neg = Gamma_(q, j) == -Gamma_(i, j);
      for (Index j = 0; j < nc && neg; ++j) neg = Gtheta_(q, j) == -Gtheta_(i, j);
      if (!neg) continue;
      mirror_row_[static_cast<std::size_t>(i)] = static_cast<int>(q);
      mirror_row_[static_cast<std::size_t>(q)] = static_cast<int>(i);
      break;
    }
  }
  // The sweep: one entry per representative row (a row without mirror, or the first of a
  // pair). Each entry starts from the earlier entry whose row differs from its own in the
  // fewest columns, where every differing column is zero in the earlier row (so the sum
  // only gains terms and nothing cancels); with no such entry it sums its own row.
  sweep_.clear();
  sweep_col_.clear();
  sweep_val_.clear();
  for (Index i = 0; i < m; ++i) {
    const int q = mirror_row_[static_cast<std::size_t>(i)];
    if (q >= 0 && q < i) continue;
    int best = -1, best_nnz = 0;
    for (Index j = 0; j < n; ++j) best_nnz += Gamma_(i, j) != 0.0 ? 1 : 0;
    for (std::size_t e = 0; e < sweep_.size(); ++e) {
      const Index p = sweep_[e].row;
      int nnz = 0;
      bool ok = true;
      for (Index j = 0; j < n && ok; ++j) {
        if (Gamma_(i, j) == Gamma_(p, j)) continue;
        ok = Gamma_(p, j) == 0.0;
        ++nnz;
      }
      if (ok && nnz < best_nnz) {
        best = static_cast<int>(e);
        best_nnz = nnz;
      }
    }
    SweepRow r{};
    r.row = static_cast<int>(i);
    r.base = best;
    r.begin = static_cast<int>(sweep_col_.size());
    for (Index j = 0; j < n; ++j) {
      const double base = best >= 0 ? Gamma_(sweep_[static_cast<std::size_t>(best)].row, j) : 0.0;
      if (Gamma_(i, j) == base) continue;
      sweep_col_.push_back(static_cast<int>(j));
      sweep_val_.push_back(Gamma_(i, j));
    }
    r.end = static_cast<int>(sweep_col_.size());
    sweep_.push_back(r);
  }
  // Bound slots: b[e] = gamma of the entry's row, b[ne + e] = gamma of its mirror.
  const int ne = static_cast<int>(sweep_.size());
  slot_of_row_.assign(static_cast<std::size_t>(m), -1);
  slot_g_.assign(static_cast<std::size_t>(2 * ne), -1);
  for (int e = 0; e < ne; ++e) {
    const int i = sweep_[static_cast<std::size_t>(e)].row;
    const int q = mirror_row_[static_cast<std::size_t>(i)];
    slot_of_row_[static_cast<std::size_t>(i)] = e;
    slot_g_[static_cast<std::size_t>(e)] = rows_[static_cast<std::size_t>(i)];
    if (q >= 0) {
      slot_of_row_[static_cast<std::size_t>(q)] = ne + e;
      slot_g_[static_cast<std::size_t>(ne + e)] = rows_[static_cast<std::size_t>(q)];
    }
  }
  // Gtheta terms by slot. A mirror's terms are the exact negations of its pair's, in the
  // same order, so one product serves both slots: b[e] += t v, b[ne + e] -= t v (t (-v) is
  // -(t v) exactly, and x + (-p) is x - p). Rows without a mirror keep their own terms.
  pair_slot_.clear();
  pair_theta_.clear();
  pair_val_.clear();
  term_slot_.clear();
  term_theta_.clear();
  term_val_.clear();
  auto own_terms = [&](int i) {
    for (int k = gt_row_ptr_[static_cast<std::size_t>(i)];
         k < gt_row_ptr_[static_cast<std::size_t>(i) + 1]; ++k) {
      term_slot_.push_back(slot_of_row_[static_cast<std::size_t>(i)]);
      term_theta_.push_back(gt_theta_[static_cast<std::size_t>(k)]);
      term_val_.push_back(gt_val_[static_cast<std::size_t>(k)]);
    }
  };
  for (int e = 0; e < ne; ++e) {
    const int i = sweep_[static_cast<std::size_t>(e)].row;
    const int q = mirror_row_[static_cast<std::size_t>(i)];
    const int ki = gt_row_ptr_[static_cast<std::size_t>(i)];
    const int ni = gt_row_ptr_[static_cast<std::size_t>(i) + 1] - ki;
    bool paired = q >= 0;
    if (paired) {
      const int kq = gt_row_ptr_[static_cast<std::size_t>(q)];
      paired = gt_row_ptr_[static_cast<std::size_t>(q) + 1] - kq == ni;
      for (int k = 0; k < ni && paired; ++k)
        paired =
            gt_theta_[static_cast<std::size_t>(kq + k)] ==
                gt_theta_[static_cast<std::size_t>(ki + k)] &&
            gt_val_[static_cast<std::size_t>(kq + k)] == -gt_val_[static_cast<std::size_t>(ki + k)];
    }
    if (!paired) {
      own_terms(i);
      if (q >= 0) own_terms(q);
      continue;
    }
    for (int k = 0; k < ni; ++k) {
      pair_slot_.push_back(e);
      pair_theta_.push_back(gt_theta_[static_cast<std::size_t>(ki + k)]);
      pair_val_.push_back(gt_val_[static_cast<std::size_t>(ki + k)]);
    }
  }
  bounds_dense_ = std::all_of(slot_g_.begin(), slot_g_.end(), [](int k) { return k >= 0; });
  // The sweep's common shape: every entry adds exactly one term to its base (a box row to
  // nothing, a chained row to the previous one). Then the entry is three flat arrays, the
  // base shifted by one so that y[0] = 0 stands for "no base" (0 + t is what the general
  // loop computes too).
  sweep_single_ = true;
  for (const SweepRow& r : sweep_) sweep_single_ = sweep_single_ && r.end - r.begin == 1;
  sweep_base1_.clear();
  sweep_col0_.clear();
  sweep_val0_.clear();
  if (sweep_single_)
    for (const SweepRow& r : sweep_) {
      sweep_base1_.push_back(r.base + 1);
      sweep_col0_.push_back(sweep_col_[static_cast<std::size_t>(r.begin)]);
      sweep_val0_.push_back(sweep_val_[static_cast<std::size_t>(r.begin)]);
    }
  sweep_segments_.clear();
  if (sweep_single_)
    for (int e = 0; e < ne; ++e) {
      const int base = sweep_[static_cast<std::size_t>(e)].base;
      const int kind = base < 0 ? kFree : base == e - 1 ? kChain : kGeneral;
      if (sweep_segments_.empty() || sweep_segments_.back().kind != kind ||
          sweep_segments_.back().chunk_end)
        sweep_segments_.push_back(SweepSegment{e, e, kind, false});
      SweepSegment& g = sweep_segments_.back();
      g.end = e + 1;
      g.chunk_end = g.end % kSweepChunk == 0 || g.end == ne;
    }
}

void ParametricQp::pack_k() {
  const Index n = K_.rows(), nc = K_.cols();
  k_pack_.clear();
  k_panel_ptr_.clear();
  k_panel_row_.clear();
  k_panel_rows_.clear();
  k_panel_width_.clear();
  for (Index r0 = 0; r0 < n; r0 += kPanel) {
    const int rows = static_cast<int>(std::min<Index>(kPanel, n - r0));
    const int width = rows + (rows % 2);
    k_panel_ptr_.push_back(static_cast<int>(k_pack_.size()));
    k_panel_row_.push_back(static_cast<int>(r0));
    k_panel_rows_.push_back(rows);
    k_panel_width_.push_back(width);
    for (Index j = 0; j < nc; ++j)
      for (int r = 0; r < width; ++r) k_pack_.push_back(r < rows ? K_(r0 + r, j) : 0.0);
  }
}

// The per-query kernels below are plain loops over raw arrays: the blocks are small (tens
// of rows and columns), where Eigen's general kernels spend more on dispatch than on the
// arithmetic. GCC vectorizes the inner loops.
void ParametricQp::gather(ConstVecRef theta, ConstVecRef g, LawWorkspace& ws) const {
  const double* th = theta.data();
  double* tb = ws.theta_b.data();
  const std::size_t nc = cols_.size();
  for (std::size_t j = 0; j < nc; ++j) tb[j] = th[cols_[j]];
  double* gam = ws.gamma.data();
  const int m = static_cast<int>(rows_.size());
  for (int i = 0; i < m; ++i) gam[i] = bound_at(i, th, g.data());
  double* b = ws.bounds.data();
  const std::size_t ns = slot_g_.size();
  for (std::size_t k = 0; k < ns; ++k) b[k] = std::numeric_limits<double>::infinity();
  for (int i = 0; i < m; ++i) b[slot_of_row_[static_cast<std::size_t>(i)]] = gam[i];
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

namespace {

// One panel of U_unc = K theta_b: W accumulators (W / 2 two-lane registers) over all columns;
// row r sums t_0 K(r,0) + t_1 K(r,1) + ... in that order, as the column loop of unconstrained()
// does. Two columns per iteration (the second added after the first, per row).
template <int W>
void panel_product(const double* __restrict k, const int* __restrict cols, Index nc,
                   const double* __restrict theta, int rows, double* __restrict out) {
  using lanes::Lane2;
  constexpr int L = W / 2;
  Lane2 acc[L];
  for (int r = 0; r < L; ++r) acc[r] = lanes::splat2(0.0);
  Index j = 0;
  for (; j + 1 < nc; j += 2, k += 2 * W) {
    const Lane2 t0 = lanes::splat2(theta[cols[j]]), t1 = lanes::splat2(theta[cols[j + 1]]);
    for (int r = 0; r < L; ++r) acc[r] += t0 * lanes::load2(k + 2 * r);
    for (int r = 0; r < L; ++r) acc[r] += t1 * lanes::load2(k + W + 2 * r);
  }
  if (j < nc) {
    const Lane2 t = lanes::splat2(theta[cols[j]]);
    for (int r = 0; r < L; ++r) acc[r] += t * lanes::load2(k + 2 * r);
  }
  if (rows == W) {
    for (int r = 0; r < L; ++r) lanes::store2(out + 2 * r, acc[r]);
  } else {
    for (int r = 0; r < rows; ++r) out[r] = acc[r / 2][r % 2];
  }
}

}  // namespace

void ParametricQp::unconstrained_optimum(const Vec& theta, const Vec& g, LawWorkspace& ws) const {
  const Index nc = K_.cols();
  const double* th = theta.data();
  const int* cols = cols_.data();
  double* u = ws.U_unc.data();
  for (std::size_t p = 0; p < k_panel_ptr_.size(); ++p) {
    const double* k = k_pack_.data() + k_panel_ptr_[p];
    double* out = u + k_panel_row_[p];
    const int rows = k_panel_rows_[p];
    switch (k_panel_width_[p]) {
      case 2:
        panel_product<2>(k, cols, nc, th, rows, out);
        break;
      case 4:
        panel_product<4>(k, cols, nc, th, rows, out);
        break;
      case 6:
        panel_product<6>(k, cols, nc, th, rows, out);
        break;
      case 8:
        panel_product<8>(k, cols, nc, th, rows, out);
        break;
      case 10:
        panel_product<10>(k, cols, nc, th, rows, out);
        break;
      default:
        panel_product<kPanel>(k, cols, nc, th, rows, out);
        break;
    }
  }
  fill_bounds(th, g.data(), ws);
}

// gamma by slot: g, then the Gtheta terms of each row in its order (bound_at's operations).
void ParametricQp::fill_bounds(const double* __restrict theta, const double* __restrict g,
                               LawWorkspace& ws) const {
  double* __restrict b = ws.bounds.data();
  const int* __restrict sg = slot_g_.data();
  const int ns = static_cast<int>(slot_g_.size());
  if (bounds_dense_) {
    int k = 0;
    for (; k + 4 <= ns; k += 4) {
      b[k] = g[sg[k]];
      b[k + 1] = g[sg[k + 1]];
      b[k + 2] = g[sg[k + 2]];
      b[k + 3] = g[sg[k + 3]];
    }
    for (; k < ns; ++k) b[k] = g[sg[k]];
  } else {
    const double inf = std::numeric_limits<double>::infinity();
    for (int k = 0; k < ns; ++k) b[k] = sg[k] >= 0 ? g[sg[k]] : inf;
  }
  const int ne = ns / 2;
  const int* __restrict ps = pair_slot_.data();
  const int* __restrict pt = pair_theta_.data();
  const double* __restrict pv = pair_val_.data();
  const std::size_t np = pair_slot_.size();
  for (std::size_t k = 0; k < np; ++k) {
    const double t = theta[pt[k]] * pv[k];
    b[ps[k]] += t;
    b[ps[k] + ne] -= t;
  }
  const int* __restrict ts = term_slot_.data();
  const int* __restrict tt = term_theta_.data();
  const double* __restrict tv = term_val_.data();
  const std::size_t nt = term_slot_.size();
  for (std::size_t k = 0; k < nt; ++k) b[ts[k]] += theta[tt[k]] * tv[k];
}

double ParametricQp::bound(int i, const Vec& theta, const Vec& g) const {
  return bound_at(i, theta.data(), g.data());
}

double ParametricQp::slack(int i, const LawWorkspace& ws) const {
  const double* u = ws.U_unc.data();
  double acc = -ws.bounds[slot_of_row_[static_cast<std::size_t>(i)]];
  for (int k = gamma_row_ptr_[static_cast<std::size_t>(i)];
       k < gamma_row_ptr_[static_cast<std::size_t>(i) + 1]; ++k)
    acc += gamma_val_[static_cast<std::size_t>(k)] * u[gamma_col_[static_cast<std::size_t>(k)]];
  return acc;
}

// v = Gamma_i U - gamma_i over the sweep entries, mirrors on -y_e (Gamma_q U = -Gamma_p U
// exactly). The active rows' slots hold +inf meanwhile, so they pass without a branch; a
// NaN anywhere fails (every comparison with it is false). Each entry is summed and judged
// in one pass, without branches; the verdict is looked at once per chunk of kChunk entries.
// y[0] = 0 and entry e lands in y[e + 1] (the base of an entry without one is y[0]).
bool ParametricQp::primal_feasible(IndexSpan active, double tol, LawWorkspace& ws,
                                   double& worst) const {
  constexpr int kChunk = kSweepChunk;
  // b is written (mask, restore) and read (judge) through different pointers: no restrict.
  double* b = ws.bounds.data();
  double* held = ws.held.data();
  const int* slot = slot_of_row_.data();
  const double inf = std::numeric_limits<double>::infinity();
  for (int j = 0; j < active.size; ++j) {
    held[j] = b[slot[active[j]]];
    b[slot[active[j]]] = inf;
  }
  const double* __restrict U = ws.U.data();
  double* __restrict y = ws.y.data();
  y[0] = 0.0;
  const int ne = static_cast<int>(sweep_.size());
  const double* br = b;
  const double* bp = b + ne;
  double w = worst;
  bool ok = true;
  if (sweep_single_) {
    const int* __restrict base = sweep_base1_.data();
    const int* __restrict col = sweep_col0_.data();
    const double* __restrict val = sweep_val0_.data();
    // prev: the sum of the entry before (y[e]), bitwise what a reload of y would give; a chain
    // segment keeps it in a register.
    double prev = 0.0;
    for (const SweepSegment& g : sweep_segments_) {
      for (int e = g.begin; e < g.end; ++e) {
        const double t = val[e] * U[col[e]];
        const double acc = g.kind == kFree ? 0.0 + t : g.kind == kChain ? prev + t : y[base[e]] + t;
        y[e + 1] = acc;
        prev = acc;
        const double v1 = acc - br[e], v2 = -acc - bp[e];
        const double vm = v1 > v2 ? v1 : v2;
        w = vm > w ? vm : w;
        ok = ok & (v1 <= tol) & (v2 <= tol);
      }
      if (g.chunk_end && !ok) break;
    }
  } else {
    const int* __restrict col = sweep_col_.data();
    const double* __restrict val = sweep_val_.data();
    const SweepRow* __restrict rows = sweep_.data();
    for (int e0 = 0; e0 < ne && ok; e0 += kChunk) {
      const int e1 = std::min(ne, e0 + kChunk);
      for (int e = e0; e < e1; ++e) {
        const SweepRow& r = rows[e];
        double acc = y[r.base + 1];
        for (int k = r.begin; k < r.end; ++k) acc += val[k] * U[col[k]];
        y[e + 1] = acc;
        const double v1 = acc - br[e], v2 = -acc - bp[e];
        const double vm = v1 > v2 ? v1 : v2;
        w = vm > w ? vm : w;
        ok = ok & (v1 <= tol) & (v2 <= tol);
      }
    }
  }
  for (int j = 0; j < active.size; ++j) b[slot[active[j]]] = held[j];
  worst = w;
  return ok;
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
      y(qp.m() + 1),
      bounds(2 * qp.m()),
      held(qp.n()),
      lambda(qp.n()),
      s_a(qp.n()),
      U(qp.n()),
      scratch(qp.n(), qp.n() + qp.m() + 2),
      active_mask(static_cast<std::size_t>(qp.m()), 0) {}

}  // namespace epc
