#include "epc/db/query.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "control/lanes.hpp"

namespace epc {

const char* to_string(QueryStatus s) {
  switch (s) {
    case QueryStatus::kDatabase:
      return "database";
    case QueryStatus::kFallback:
      return "fallback";
    case QueryStatus::kLastResort:
      return "last_resort";
    case QueryStatus::kRejectedInput:
      return "rejected_input";
  }
  return "unknown";
}

namespace {
using lanes::Lane2;
using lanes::load2;
using lanes::store2;

// The finiteness and magnitude verdict of the stacking: copy_finite adds (x k) * 0 of every
// entry into one of four two-lane accumulators: that is 0 when x k is finite and NaN when it
// overflows or x is not finite, and a NaN survives the sums. With k = DBL_MAX / limit, x k
// overflows exactly when |x| exceeds the field's magnitude limit (up to one rounding); k = 0
// (no limit) still catches inf and NaN. Every term is +-0 or NaN, so the verdict (the total is
// zero) does not depend on how the terms are grouped: eight lanes keep the adds off one
// dependency chain.
struct FiniteAcc {
  Lane2 a[4] = {};
  bool finite() const {
    const Lane2 s = (a[0] + a[1]) + (a[2] + a[3]);
    return s[0] + s[1] == 0.0;
  }
};

// Copies src (n) to dst, accumulating the verdict: the stacking, the finiteness check and the
// magnitude check in one pass with two multiplies and an add per pair of entries.
inline void copy_finite(const double* __restrict src, double* __restrict dst, Index n, double k,
                        FiniteAcc& acc) {
  const Lane2 kk = {k, k}, zero = {0.0, 0.0};
  Lane2 a0 = acc.a[0], a1 = acc.a[1], a2 = acc.a[2], a3 = acc.a[3];
  Index i = 0;
  for (; i + 8 <= n; i += 8) {
    const Lane2 x0 = load2(src + i), x1 = load2(src + i + 2), x2 = load2(src + i + 4),
                x3 = load2(src + i + 6);
    store2(dst + i, x0);
    store2(dst + i + 2, x1);
    store2(dst + i + 4, x2);
    store2(dst + i + 6, x3);
    a0 += (x0 * kk) * zero;
    a1 += (x1 * kk) * zero;
    a2 += (x2 * kk) * zero;
    a3 += (x3 * kk) * zero;
  }
  for (; i + 2 <= n; i += 2) {
    const Lane2 x = load2(src + i);
    store2(dst + i, x);
    a0 += (x * kk) * zero;
  }
  if (i < n) {
    dst[i] = src[i];
    a1[0] += (src[i] * k) * 0.0;
  }
  acc.a[0] = a0;
  acc.a[1] = a1;
  acc.a[2] = a2;
  acc.a[3] = a3;
}

// copy_finite for the input bounds, which run-time callers may only tighten: dst receives
// min(x, nominal) and the return value is the sum of x - dst, positive exactly when a bound was
// looser than the nominal one (the count is taken off this path, only then). The terms are
// non-negative (a NaN fails the verdict first), so the sign of their sum does not depend on
// the grouping either.
inline double copy_tightened(const double* __restrict src, const double* __restrict nominal,
                             double* __restrict dst, Index n, double k, FiniteAcc& acc) {
  const Lane2 kk = {k, k}, zero = {0.0, 0.0};
  Lane2 a0 = acc.a[0], a1 = acc.a[1], s0 = zero, s1 = zero;
  Index i = 0;
  for (; i + 4 <= n; i += 4) {
    const Lane2 x0 = load2(src + i), x1 = load2(src + i + 2);
    const Lane2 m0 = load2(nominal + i), m1 = load2(nominal + i + 2);
    const Lane2 y0 = lanes::min2(x0, m0), y1 = lanes::min2(x1, m1);
    store2(dst + i, y0);
    store2(dst + i + 2, y1);
    a0 += (x0 * kk) * zero;
    a1 += (x1 * kk) * zero;
    s0 += x0 - y0;
    s1 += x1 - y1;
  }
  double s = (s0[0] + s0[1]) + (s1[0] + s1[1]);
  for (; i < n; ++i) {
    const double y = std::min(src[i], nominal[i]);
    dst[i] = y;
    a0[0] += (src[i] * k) * 0.0;
    s += src[i] - y;
  }
  acc.a[0] = a0;
  acc.a[1] = a1;
  return s;
}

// The scale of copy_finite for a magnitude limit.
inline double overflow_scale(double limit) {
  return std::numeric_limits<double>::max() / limit;
}

bool within(ConstVecRef v, double limit) {
  return v.size() == 0 || v.cwiseAbs().maxCoeff() <= limit;
}

// The field with an entry beyond its magnitude limit (ParameterLimits), or nullptr; the exact
// test behind copy_finite's, taken only when that one fired.
const char* beyond_limits(const ParameterLimits& l, const MpcParameters& p) {
  if (!within(p.r, l.reference))
    return "reference: an entry beyond the artifact's limits/reference";
  if (!within(p.c, l.c)) return "c: an entry beyond the artifact's limits/c";
  if (!within(p.uref, l.uref)) return "uref: an entry beyond the artifact's limits/uref";
  if (!within(p.gx, l.gx)) return "gx: an entry beyond the artifact's limits/gx";
  if (!within(p.gu, l.gu)) return "gu: an entry beyond the artifact's limits/gu";
  return nullptr;
}

QpSettings fallback_settings(const Database& db) {
  QpSettings s;
  s.max_iterations = db.data().fallback.max_iterations;
  return s;
}
}  // namespace

QueryWorkspace::QueryWorkspace(const Database& db) : db_(&db) {
  const ParameterLayout& L = db.layout();
  for (int b = 0; b < static_cast<int>(db.blocks().blocks.size()); ++b)
    law_ws_.emplace_back(db.block_qp(b));
  const FallbackProblem& f = db.fallback();
  int max_n = 0;
  for (std::size_t b = 0; b < f.block_qps.size(); ++b) {
    const ParametricQp& q = f.block_qps[b];
    fallback_ws_.emplace_back(q);
    const int ns = static_cast<int>(f.soft_rows[b].size());
    fallback_qp_.emplace_back(q.n(), q.m(), ns, fallback_settings(db));
    const Vec S = Vec::Constant(ns, db.data().fallback.slack_weight);
    const bool ok =
        fallback_qp_.back().setup(q.H(), q.Gamma(), IndexSpan{f.soft_rows[b].data(), ns}, S);
    (void)ok;  // H is positive definite by construction; a failure answers kNotSetUp later
    fallback_warm_.emplace_back(static_cast<std::size_t>(q.n() + ns + 1), 0);
    fallback_warm_size_.push_back(0);
    max_n = std::max(max_n, q.n());
  }
  fallback_done_.assign(f.block_qps.size(), 0);
  int max_block_n = 0;
  for (int b = 0; b < static_cast<int>(db.blocks().blocks.size()); ++b) {
    const ParametricQp& q = db.block_qp(b);
    exact_qp_.emplace_back(q.n(), q.m(), 0, fallback_settings(db));
    const bool ok = exact_qp_.back().setup(q.H(), q.Gamma(), IndexSpan{}, Vec());
    (void)ok;  // as for the fallback: a failure answers kNotSetUp, and the block goes soft
    max_block_n = std::max(max_block_n, q.n());
  }
  solved_last_.assign(db.blocks().blocks.size(), 0);
  exact_h_.resize(std::max(1, max_block_n));
  warm_rows_.resize(static_cast<std::size_t>(std::max(1, max_block_n)));
  fallback_h_.resize(max_n);
  theta_.resize(L.theta_size());
  g_.resize(L.bound_size());
  theta_f_.resize(static_cast<Index>(f.theta_index.size()));
  g_f_.resize(static_cast<Index>(f.bound_index.size()));
  plan_ = Vec::Zero(L.N * L.nu);
  u_block_.resize(std::max(1, L.nu));
  previous_.assign(db.blocks().blocks.size(), -1);
  used_.assign(db.blocks().blocks.size(), -1);
  for (const auto& tb : db.data().tables)
    stamp_.emplace_back(static_cast<std::size_t>(tb.oriented()), 0u);
  recency_.resize(db.data().tables.size());
  for (std::size_t t = 0; t < recency_.size(); ++t) {
    const std::size_t n = static_cast<std::size_t>(db.data().tables[t].oriented());
    recency_[t].next.assign(n, -1);
    recency_[t].prev.assign(n, -1);
    recency_[t].last_use.assign(n, 0);
  }
  reset_importance();
  last_u0_ = db.safe_input();
  gu_nominal_ = MpcParameters::nominal(db.data().problem).gu;
  const ParameterLimits& l = db.data().limits;
  const double limits[5] = {l.reference, l.c, l.uref, l.gx, l.gu};
  for (int field = 0; field < 5; ++field) limit_scale_[field] = overflow_scale(limits[field]);
}

void QueryWorkspace::reset() {
  std::fill(previous_.begin(), previous_.end(), -1);
  std::fill(used_.begin(), used_.end(), -1);
  std::fill(fallback_warm_size_.begin(), fallback_warm_size_.end(), 0);
  std::fill(solved_last_.begin(), solved_last_.end(), 0);
  has_last_ = false;
  last_u0_ = db_->safe_input();
}

void QueryWorkspace::reset_importance() {
  for (std::size_t t = 0; t < recency_.size(); ++t) {
    RecencyList& l = recency_[t];
    const std::vector<int>& ord = db_->importance_order(static_cast<int>(t));
    const int n = static_cast<int>(ord.size());
    for (int i = 0; i < n; ++i) {
      const auto o = static_cast<std::size_t>(ord[static_cast<std::size_t>(i)]);
      l.prev[o] = i > 0 ? ord[static_cast<std::size_t>(i - 1)] : -1;
      l.next[o] = i + 1 < n ? ord[static_cast<std::size_t>(i + 1)] : -1;
      l.last_use[o] = 0;
    }
    l.head = n > 0 ? ord.front() : -1;
    l.tail = n > 0 ? ord.back() : -1;
  }
  tick_ = 0;
}

void QueryWorkspace::touch(int t, int o) {
  RecencyList& l = recency_[static_cast<std::size_t>(t)];
  const auto uo = static_cast<std::size_t>(o);
  l.last_use[uo] = tick_;
  if (l.head == o) return;
  // Unlink o (it has a predecessor, since it is not the head), then link it in front.
  const int p = l.prev[uo], n = l.next[uo];
  l.next[static_cast<std::size_t>(p)] = n;
  if (n >= 0)
    l.prev[static_cast<std::size_t>(n)] = p;
  else
    l.tail = p;
  l.prev[uo] = -1;
  l.next[uo] = l.head;
  l.prev[static_cast<std::size_t>(l.head)] = o;
  l.head = o;
}

int QueryWorkspace::oriented_rows(int b, int o, int* out) const {
  const PackedTable& pt = db_->packed(db_->blocks().blocks[static_cast<std::size_t>(b)].table);
  const int32_t* rec = pt.ints.data() + pt.head[static_cast<std::size_t>(o)];
  for (int i = 0; i < rec[0]; ++i) out[i] = rec[3 + i];
  return rec[0];
}

LawCheck QueryWorkspace::check_candidate(int b, int o, const QueryOptions& options) {
  const int t = db_->blocks().blocks[static_cast<std::size_t>(b)].table;
  const PackedTable& pt = db_->packed(t);
  const ParametricQp& qp = db_->block_qp(b);
  LawWorkspace& ws = law_ws_[static_cast<std::size_t>(b)];
  // The controller's record (Database::packed): its rows, oriented already, and M_a.
  const int32_t* rec = pt.ints.data() + pt.head[static_cast<std::size_t>(o)];
  const IndexSpan rows{rec + 3, rec[0]};
  switch (options.form) {
    case LawForm::kCompact: {
      // The lazy form: only U_unc and the bounds were prepared for this block (query()).
      const double* M = pt.mats.data() + rec[2];
      return compact_check_lazy(qp, rows, M, options.tolerances, ws);
    }
    case LawForm::kEForm:
      return db_->eform(b, o).check(qp, options.tolerances, ws);
    case LawForm::kUncached:
      return uncached_check(qp, rows, options.tolerances, ws);
  }
  return LawCheck{};
}

// After a passing check_candidate(b, o): write the block's first inputs (and plan).
void QueryWorkspace::apply_hit(int b, int o, const QueryOptions& options, VecRef u0) {
  const ParametricQp& qp = db_->block_qp(b);
  LawWorkspace& ws = law_ws_[static_cast<std::size_t>(b)];
  const int nf = qp.nu_first();
  (void)o;
  // Every form leaves the plan of a passing check in ws.U (the compact form: U_unc - W_a
  // lambda_a, bitwise what compact_first_input and compact_plan give).
  const double* U = ws.U.data();
  for (int i = 0; i < nf; ++i) u0(qp.vars()[static_cast<std::size_t>(i)]) = U[i];
  if (options.want_plan)
    for (std::size_t i = 0; i < qp.vars().size(); ++i)
      plan_(qp.vars()[i]) = ws.U(static_cast<Index>(i));
}

// The exact QP of block b (horizon N, every row hard): h = Htheta theta_b and gamma from the
// gathered parameters, started from the solver's own last active set when the block's last
// tick was a solve (its factorization is kept) and otherwise from the rows of candidate warm_o.
// An optimal active set that a stored controller holds is checked with that controller's law,
// so that the answer is the database's to the bit; otherwise the solver's first inputs are the
// command (the exact MPC optimum, verified by SoftConstrainedQp).
int QueryWorkspace::solve_block(int b, int warm_o, const QueryOptions& options, VecRef u0,
                                QueryResult& result) {
  const ParametricQp& qp = db_->block_qp(b);
  LawWorkspace& ws = law_ws_[static_cast<std::size_t>(b)];
  SoftConstrainedQp& solver = exact_qp_[static_cast<std::size_t>(b)];
  const auto bu = static_cast<std::size_t>(b);
  // gather() leaves U_unc and the bounds the checks read bitwise as they were.
  qp.gather(theta_, g_, ws);
  auto h = exact_h_.head(qp.n());
  qp.linear_term(ws, h);
  int warm_n = 0;
  if (options.warm_start == WarmStart::kCold) {
    warm_n = 0;
  } else if (solved_last_[bu]) {
    const IndexSpan a = solver.active_set();
    warm_n = std::min(a.size, static_cast<int>(warm_rows_.size()));
    std::copy(a.begin(), a.begin() + warm_n, warm_rows_.begin());
  } else if (warm_o >= 0) {
    warm_n = oriented_rows(b, warm_o, warm_rows_.data());
  }
  // Verified below only where no stored law checks the same answer.
  const QpStatus st = solver.solve_unverified(h, ws.gamma, IndexSpan{warm_rows_.data(), warm_n});
  ++result.solves;
  result.solve_iterations += solver.iterations();
  if (st != QpStatus::kOptimal || !solver.solution().allFinite()) {
    solved_last_[bu] = 0;
    return -2;
  }
  solved_last_[bu] = 1;
  const int t = db_->blocks().blocks[bu].table;
  const int o = db_->find_controller(t, solver.active_set());
  if (o >= 0 && stamp_[static_cast<std::size_t>(t)][static_cast<std::size_t>(o)] != generation_) {
    // The stored law's KKT check verifies the optimum and gives the answer the database's bits
    // (part of the solve: not a candidate of the search, so the budgets do not count it).
    stamp_[static_cast<std::size_t>(t)][static_cast<std::size_t>(o)] = generation_;
    if (check_candidate(b, o, options).applies) return o;
  }
  if (!solver.verify_solution(ws.gamma)) {
    solved_last_[bu] = 0;
    return -2;
  }
  for (int i = 0; i < qp.nu_first(); ++i)
    u0(qp.vars()[static_cast<std::size_t>(i)]) = solver.solution()(i);
  return -1;
}

bool QueryWorkspace::solve_fallback_block(int fb, VecRef u0, QueryResult& result) {
  const FallbackProblem& f = db_->fallback();
  const ParametricQp& q = f.block_qps[static_cast<std::size_t>(fb)];
  LawWorkspace& ws = fallback_ws_[static_cast<std::size_t>(fb)];
  SoftConstrainedQp& qp = fallback_qp_[static_cast<std::size_t>(fb)];
  q.gather(theta_f_, g_f_, ws);
  auto h = fallback_h_.head(q.n());
  q.linear_term(ws, h);
  std::vector<int>& warm = fallback_warm_[static_cast<std::size_t>(fb)];
  int& warm_n = fallback_warm_size_[static_cast<std::size_t>(fb)];
  const QpStatus st = qp.solve(h, ws.gamma, IndexSpan{warm.data(), warm_n});
  result.fallback_iterations += qp.iterations();
  if (st != QpStatus::kOptimal || !qp.solution().allFinite()) {
    warm_n = 0;
    return false;
  }
  const IndexSpan a = qp.active_set();
  warm_n = std::min(a.size, static_cast<int>(warm.size()));
  std::copy(a.begin(), a.begin() + warm_n, warm.begin());
  for (int i = 0; i < q.nu_first(); ++i)
    u0(q.vars()[static_cast<std::size_t>(i)]) = qp.solution()(i);
  return true;
}

// The clipped unconstrained law of block b (the compact form's U_unc), or the safe input.
void QueryWorkspace::last_resort(int b, VecRef u0) {
  const ParametricQp& qp = db_->block_qp(b);
  LawWorkspace& ws = law_ws_[static_cast<std::size_t>(b)];
  qp.gather(theta_, g_, ws);  // the compact form's lazy path gathered nothing
  qp.unconstrained(ws);
  for (int i = 0; i < qp.nu_first(); ++i) {
    const int v = qp.vars()[static_cast<std::size_t>(i)];
    double u = ws.U_unc(i);
    if (!std::isfinite(u)) u = db_->safe_input()(v);
    u0(v) = std::min(std::max(u, db_->input_lower()(v)), db_->input_upper()(v));
  }
}

QueryResult QueryWorkspace::query(const MpcParameters& p, const QueryOptions& options, VecRef u0) {
  QueryResult result;
  const Database& db = *db_;
  const int nblocks = static_cast<int>(db.blocks().blocks.size());
  result.blocks = nblocks;
  const int nu = db.layout().nu;
  if (u0.size() != nu) {
    result.rejected_field = "u0: expected nu entries";
    return result;
  }
  // Sizes first, then finiteness in one pass over the stacked copy.
  const ParameterLayout& L = db.layout();
  const char* bad = nullptr;
  if (p.r.size() != L.N * L.nx)
    bad = "reference: expected N*nx entries";
  else if (p.c.size() != L.nx)
    bad = "c: expected nx entries";
  else if (p.uref.size() != L.N * L.nu)
    bad = "uref: expected N*nu entries";
  else if (p.gx.size() != L.mx)
    bad = "gx: expected one bound per state-constraint row";
  else if (p.gu.size() != L.mu)
    bad = "gu: expected one bound per input-constraint row";
  if (!bad) {
    // theta = [r; c; uref], g = [gx; gu] (ParameterLayout::stack), checked as copied.
    const Index nr = L.N * L.nx;
    FiniteAcc acc;
    double* th = theta_.data();
    const double* k = limit_scale_;
    copy_finite(p.r.data(), th, nr, k[0], acc);
    copy_finite(p.c.data(), th + nr, L.nx, k[1], acc);
    copy_finite(p.uref.data(), th + nr + L.nx, L.N * L.nu, k[2], acc);
    copy_finite(p.gx.data(), g_.data(), L.mx, k[3], acc);
    // Run-time input bounds may only tighten the nominal ones (robust margins do): a looser
    // one would let a command leave the vehicle's input box, so it is replaced and counted.
    const double looser =
        copy_tightened(p.gu.data(), gu_nominal_.data(), g_.data() + L.mx, L.mu, k[4], acc);
    if (!acc.finite()) {
      bad = db.mpc().check_parameters(p);
      if (!bad) bad = beyond_limits(db.data().limits, p);
    }
    if (!bad && looser > 0.0)
      for (Index i = 0; i < L.mu; ++i) result.clamped_bounds += p.gu(i) > gu_nominal_(i);
  }
  if (bad) {
    result.rejected_field = bad;
    u0 = has_last_ ? last_u0_ : db.safe_input();
    return result;
  }
  if (options.form == LawForm::kEForm && !db.has_eform_cache()) {
    result.rejected_field = "options.form: the E form needs DatabaseOptions::eform_cache";
    u0 = has_last_ ? last_u0_ : db.safe_input();
    return result;
  }
  // A constant row (no decision variable) that is violated makes the hard QP infeasible:
  // no stored controller can be optimal, every block goes to the fallback.
  bool infeasible = false;
  for (int r : db.blocks().constant_rows) {
    const double gamma = g_(r) + db.mpc().gamma_c().row(r).dot(p.c);
    if (gamma < -options.tolerances.primal) infeasible = true;
  }

  ++tick_;  // the clock of the importance of Alg. 1: ticks that reach the blocks
  int budget = options.max_candidates > 0 ? options.max_candidates : -1;  // over all blocks
  bool any_fallback = false, any_last_resort = false;
  std::fill(fallback_done_.begin(), fallback_done_.end(), 0);
  bool fallback_params_ready = false;
  for (int b = 0; b < nblocks; ++b) {
    const ParametricQp& qp = db.block_qp(b);
    LawWorkspace& ws = law_ws_[static_cast<std::size_t>(b)];
    // The compact form needs U_unc and the bounds only; a slack is computed for the rows a
    // candidate reads. The E forms read the gathered theta_b and gamma.
    if (options.form == LawForm::kCompact)
      qp.unconstrained_optimum(theta_, g_, ws);
    else
      qp.gather(theta_, g_, ws);
    const int t = db.blocks().blocks[static_cast<std::size_t>(b)].table;
    const ControllerTableData& tb = db.table(t);
    std::vector<std::uint32_t>& stamp = stamp_[static_cast<std::size_t>(t)];
    if (++generation_ == 0) {  // wrapped: clear every stamp once
      for (auto& s : stamp_) std::fill(s.begin(), s.end(), 0u);
      generation_ = 1;
    }
    const int prev = previous_[static_cast<std::size_t>(b)];
    // This block's checks: the Markov-derived budget of its table (after a reset the cold
    // one), an explicit one, or none; `budget` caps all blocks together.
    int block_budget = -1;
    if (options.order == QueryOrder::kMarkov) {
      const int want = prev >= 0 ? options.candidate_budget : options.cold_budget;
      block_budget = want > 0    ? want
                     : want == 0 ? -1
                     : prev >= 0 ? db.candidate_budget(t)
                                 : db.cold_budget(t);
    } else if (options.candidate_budget > 0) {
      block_budget = options.candidate_budget;
    }
    int found = -1;
    // What the checks learned for a solve: the first candidate (the likeliest) and the one
    // with the smallest violation.
    int first = -1, nearest = -1;
    double nearest_worst = std::numeric_limits<double>::infinity();
    auto try_candidate = [&](int o) {
      if (stamp[static_cast<std::size_t>(o)] == generation_) return false;
      stamp[static_cast<std::size_t>(o)] = generation_;
      if (budget == 0 || block_budget == 0) return false;
      if (budget > 0) --budget;
      if (block_budget > 0) --block_budget;
      ++result.candidates_checked;
      const LawCheck c = check_candidate(b, o, options);
      if (c.applies) {
        found = o;
        return true;
      }
      if (first < 0) first = o;
      if (c.worst < nearest_worst) {  // NaN never wins
        nearest_worst = c.worst;
        nearest = o;
      }
      return false;
    };
    auto more = [&]() { return found < 0 && budget != 0 && block_budget != 0; };
    if (!infeasible) {
      if (options.order == QueryOrder::kMarkov) {
        if (prev >= 0) {
          // Omega(prev) from prev's record: after its rows.
          const PackedTable& pt = db.packed(t);
          const int32_t* rec = pt.ints.data() + pt.head[static_cast<std::size_t>(prev)];
          const int32_t* succ = rec + 3 + rec[0];
          for (int i = 0; i < rec[1] && more(); ++i) try_candidate(succ[i]);
        }
        for (std::size_t i = 0; i < tb.cold_order.size() && more(); ++i)
          try_candidate(tb.cold_order[i]);
      } else if (options.order == QueryOrder::kImportanceScan) {
        const std::vector<int>& ord = db.importance_order(t);
        for (std::size_t i = 0; i < ord.size() && more(); ++i) try_candidate(ord[i]);
      } else {
        // Alg. 1: the table sorted by last use. The list changes only after the checks (touch).
        const RecencyList& l = recency_[static_cast<std::size_t>(t)];
        for (int o = l.head; o >= 0 && more(); o = l.next[static_cast<std::size_t>(o)])
          try_candidate(o);
      }
    }
    if (found >= 0) solved_last_[static_cast<std::size_t>(b)] = 0;
    // No candidate within the budget: the exact QP, started from what the checks learned.
    bool solved = false;
    // A table without controllers (compiler::fallback_database: the soft fallback on its own)
    // has nothing to start from or to find: such a block goes to the soft fallback directly.
    if (found < 0 && !infeasible && options.miss == MissPolicy::kSolve && tb.oriented() > 0) {
      const int warm = options.warm_start == WarmStart::kNearest        ? nearest
                       : options.warm_start == WarmStart::kMostProbable ? first
                                                                        : -1;
      const int o = solve_block(b, warm, options, u0, result);
      if (o >= 0) {
        found = o;
        ++result.blocks_found_by_solve;
      } else if (o == -1) {
        solved = true;
      }
    } else if (found < 0) {
      solved_last_[static_cast<std::size_t>(b)] = 0;
    }
    if (found >= 0) {
      // `found` was the last candidate checked, so the workspace holds its multipliers.
      apply_hit(b, found, options, u0);
      touch(t, found);  // Alg. 1 line 10: importance <- current time
      previous_[static_cast<std::size_t>(b)] = found;
      used_[static_cast<std::size_t>(b)] = found;
      ++result.blocks_hit;
      continue;
    }
    // The Markov state keeps the last controller that applied: after a miss the vehicle is
    // usually still next to its region, so its successors remain the best first guesses.
    used_[static_cast<std::size_t>(b)] = -1;
    any_fallback = true;
    if (solved) {
      ++result.blocks_solved;
      continue;
    }
    ++result.blocks_soft;
    // Fallback for the first-step inputs of this block.
    if (!fallback_params_ready) {
      const FallbackProblem& f = db.fallback();
      for (std::size_t i = 0; i < f.theta_index.size(); ++i)
        theta_f_(static_cast<Index>(i)) = theta_(f.theta_index[i]);
      for (std::size_t i = 0; i < f.bound_index.size(); ++i)
        g_f_(static_cast<Index>(i)) = g_(f.bound_index[i]);
      fallback_params_ready = true;
    }
    bool ok = true;
    for (int i = 0; i < qp.nu_first(); ++i) {
      const int v = qp.vars()[static_cast<std::size_t>(i)];
      const int fb = db.fallback().block_of_first_input[static_cast<std::size_t>(v)];
      if (fb < 0) {
        ok = false;
        continue;
      }
      if (fallback_done_[static_cast<std::size_t>(fb)]) continue;
      fallback_done_[static_cast<std::size_t>(fb)] = 1;
      ok = solve_fallback_block(fb, u0, result) && ok;
    }
    if (!ok) {
      last_resort(b, u0);
      any_last_resort = true;
    }
  }
  result.status = any_last_resort ? QueryStatus::kLastResort
                  : any_fallback  ? QueryStatus::kFallback
                                  : QueryStatus::kDatabase;
  // The final check of every answer: the command is finite and inside the nominal input box.
  // A database or fallback answer that leaves the box by more than the primal tolerance was
  // corrupted by rounding (parameters near the magnitude limits) or is not the MPC's: it is
  // clipped and reported as a last resort. Within the tolerance it is only clipped.
  const Vec& lo = db.input_lower();
  const Vec& hi = db.input_upper();
  for (int i = 0; i < nu; ++i) {
    double u = u0(i);
    if (!std::isfinite(u)) {
      u = db.safe_input()(i);
      result.status = QueryStatus::kLastResort;
    }
    if (u < lo(i) || u > hi(i)) {
      const double bound = u < lo(i) ? lo(i) : hi(i);
      if (std::abs(u - bound) > options.tolerances.primal * std::max(1.0, std::abs(bound)))
        result.status = QueryStatus::kLastResort;
      u = std::min(std::max(u, lo(i)), hi(i));
    }
    u0(i) = u;
  }
  last_u0_ = u0;
  has_last_ = true;
  return result;
}

}  // namespace epc
