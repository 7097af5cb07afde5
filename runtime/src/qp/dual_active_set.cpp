#include "epc/qp/dual_active_set.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace epc {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kInf = std::numeric_limits<double>::infinity();
// Daniel-Gragg-Kaufman-Stewart criterion: one Gram-Schmidt pass that removes more than
// 1/sqrt(2) of a vector's norm loses orthogonality to rounding, so it is repeated once;
// "twice is enough" then holds to working precision.
constexpr double kReorthogonalize = 0.70710678118654752;
// Updates (adds and drops) applied to one factorization before a warm start rebuilds it
// from the rows instead of reusing it. Each update is backward stable, so orthogonality
// degrades only like (number of updates) * eps; this keeps it at about 1e-13.
constexpr int kRefreshAfterUpdates = 256;

QpSettings sanitized(QpSettings s) {
  const QpSettings defaults;
  if (s.max_iterations < 0) s.max_iterations = 0;
  if (!(s.feasibility_tol >= 0.0) || !std::isfinite(s.feasibility_tol))
    s.feasibility_tol = defaults.feasibility_tol;
  if (!(s.dependency_tol >= 0.0) || !std::isfinite(s.dependency_tol))
    s.dependency_tol = defaults.dependency_tol;
  return s;
}

// The triangular solves below take the reciprocals of the diagonal: a division on the
// dependency chain of a solve costs several times a multiplication, and these solves are most
// of a warm-started solve.

// x := L^-1 x for lower-triangular L (column oriented, so every inner loop is contiguous).
void lower_solve(const Mat& l, const Vec& inv_diag, double* x, int n) {
  for (int j = 0; j < n; ++j) {
    const double xj = x[j] * inv_diag[j];
    x[j] = xj;
    const double* col = l.col(j).data();
    for (int i = j + 1; i < n; ++i) x[i] -= xj * col[i];
  }
}

// x := L^-T x, given Lt = L' (upper triangular): column oriented like lower_solve, so that the
// inner loop is a contiguous axpy instead of a dot product (which the compiler may not
// vectorize without reassociating).
void lower_transpose_solve(const Mat& lt, const Vec& inv_diag, double* x, int n) {
  for (int j = n - 1; j >= 0; --j) {
    const double xj = x[j] * inv_diag[j];
    x[j] = xj;
    const double* col = lt.col(j).data();
    for (int i = 0; i < j; ++i) x[i] -= xj * col[i];
  }
}

// x := R^-1 x for the leading q x q upper-triangular block of R.
void upper_solve(const Mat& r, const Vec& inv_diag, double* x, int q) {
  for (int j = q - 1; j >= 0; --j) {
    const double xj = x[j] * inv_diag[j];
    x[j] = xj;
    const double* col = r.col(j).data();
    for (int i = 0; i < j; ++i) x[i] -= xj * col[i];
  }
}

// x := R^-T x for the leading q x q upper-triangular block of R. Row j of R' is column j of R,
// so this is a sequence of dot products; Eigen's dot is explicitly vectorized.
void upper_transpose_solve(const Mat& r, const Vec& inv_diag, Vec& x, int q) {
  for (int j = 0; j < q; ++j) x[j] = (x[j] - r.col(j).head(j).dot(x.head(j))) * inv_diag[j];
}

}  // namespace

const char* to_string(QpStatus s) {
  switch (s) {
    case QpStatus::kOptimal:
      return "optimal";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kIterationLimit:
      return "iteration limit";
    case QpStatus::kInvalidInput:
      return "invalid input";
    case QpStatus::kNotSetUp:
      return "not set up";
    case QpStatus::kNumericalFailure:
      return "numerical failure";
  }
  return "unknown";
}

DualActiveSetQp::DualActiveSetQp(int n, int m, const QpSettings& settings)
    : n_(std::max(n, 0)),
      m_(std::max(m, 0)),
      settings_(sanitized(settings)),
      l_(Mat::Zero(n_, n_)),
      lt_(Mat::Zero(n_, n_)),
      l_inv_diag_(Vec::Zero(n_)),
      gt_(Mat::Zero(n_, m_)),
      row_norm_(Vec::Zero(m_)),
      inv_row_norm_(Vec::Ones(m_)),
      q_(Mat::Zero(n_, n_)),
      r_(Mat::Zero(n_, n_)),
      r_inv_diag_(Vec::Zero(n_)),
      active_(static_cast<std::size_t>(n_), -1),
      lambda_active_(Vec::Zero(n_)),
      in_active_(static_cast<std::size_t>(m_), 0),
      in_warm_(static_cast<std::size_t>(m_), 0),
      warm_rows_(static_cast<std::size_t>(m_), -1),
      sorted_active_(static_cast<std::size_t>(n_), -1),
      c_(Vec::Zero(n_)),
      y_(Vec::Zero(n_)),
      slack_(Vec::Zero(m_)),
      d_(Vec::Zero(n_)),
      e_(Vec::Zero(n_)),
      z_(Vec::Zero(n_)),
      r_step_(Vec::Zero(n_)),
      u_(Vec::Zero(n_)),
      lambda_(Vec::Zero(m_)) {}

bool DualActiveSetQp::setup(ConstMatRef H, ConstMatRef Gamma) {
  reset();
  if (H.rows() != n_ || H.cols() != n_ || Gamma.rows() != m_ || Gamma.cols() != n_) return false;
  if (!H.allFinite() || !Gamma.allFinite()) return false;

  // Cholesky of the symmetric part. The pivot floor rejects matrices that are positive
  // definite only up to rounding: their L^-1 would amplify every later rounding error.
  double max_diag = 0.0;
  for (int j = 0; j < n_; ++j) max_diag = std::max(max_diag, std::abs(H(j, j)));
  const double pivot_floor = 4.0 * n_ * kEps * max_diag;
  l_.setZero();
  for (int j = 0; j < n_; ++j) {
    const double pivot = H(j, j) - l_.row(j).head(j).squaredNorm();
    if (!(pivot > pivot_floor)) return false;
    const double ljj = std::sqrt(pivot);
    l_(j, j) = ljj;
    l_inv_diag_[j] = 1.0 / ljj;
    for (int i = j + 1; i < n_; ++i) {
      const double hij = 0.5 * (H(i, j) + H(j, i));
      l_(i, j) = (hij - l_.row(i).head(j).dot(l_.row(j).head(j))) / ljj;
    }
  }

  lt_ = l_.transpose();
  for (int i = 0; i < m_; ++i) {
    double* g = gt_.col(i).data();
    for (int k = 0; k < n_; ++k) g[k] = Gamma(i, k);
    lower_solve(l_, l_inv_diag_, g, n_);
    const double norm = gt_.col(i).norm();
    row_norm_[i] = norm;
    inv_row_norm_[i] = norm > 0.0 ? 1.0 / norm : 1.0;
  }
  set_up_ = true;
  return true;
}

void DualActiveSetQp::reset() {
  set_up_ = false;
  status_ = QpStatus::kNotSetUp;
  clear_active();
  reported_active_ = 0;
}

void DualActiveSetQp::clear_active() {
  for (int k = 0; k < q_count_; ++k) in_active_[active_[k]] = 0;
  q_count_ = 0;
  updates_since_fresh_ = 0;
}

// z_ := (I - Q1 Q1') g_row and d_ := Q1' g_row (first q entries); returns ||z_||.
double DualActiveSetQp::project(int row) {
  const int q = q_count_;
  const auto g = gt_.col(row);
  z_ = g;
  if (q == 0) return z_.norm();
  const auto q1 = q_.leftCols(q);
  d_.head(q).noalias() = q1.transpose() * g;
  z_.noalias() -= q1 * d_.head(q);
  double z_norm = z_.norm();
  if (z_norm < kReorthogonalize * row_norm_[row]) {
    e_.head(q).noalias() = q1.transpose() * z_;
    z_.noalias() -= q1 * e_.head(q);
    d_.head(q) += e_.head(q);
    z_norm = z_.norm();
  }
  return z_norm;
}

// Appends `row` using the projection left by project(row): the new column of Q1 is the
// normalized residual and the new column of R is [Q1' g; ||z||].
void DualActiveSetQp::append(int row, double z_norm, double multiplier) {
  const int q = q_count_;
  q_.col(q) = z_ / z_norm;
  r_.col(q).head(q) = d_.head(q);
  r_(q, q) = z_norm;
  r_inv_diag_[q] = 1.0 / z_norm;
  active_[q] = row;
  lambda_active_[q] = multiplier;
  in_active_[row] = 1;
  ++q_count_;
  ++updates_since_fresh_;
}

// Removes the row at factorization position pos. Deleting column pos of R leaves an upper
// Hessenberg block; Givens rotations on rows (j, j+1) restore the triangle, and the same
// rotations applied to columns (j, j+1) of Q1 keep Q1 R equal to the remaining rows. The last
// column of Q1 then spans nothing that is still active and is discarded.
void DualActiveSetQp::drop(int pos) {
  const int q = q_count_;
  in_active_[active_[pos]] = 0;
  for (int j = pos + 1; j < q; ++j) {
    r_.col(j - 1).head(j + 1) = r_.col(j).head(j + 1);
    r_inv_diag_[j - 1] = r_inv_diag_[j];
    active_[j - 1] = active_[j];
    lambda_active_[j - 1] = lambda_active_[j];
  }
  for (int j = pos; j < q - 1; ++j) {
    const double a = r_(j, j);
    const double b = r_(j + 1, j);
    const double h = std::hypot(a, b);
    if (h == 0.0) continue;  // cannot happen for an independent set; keeps NaN out regardless
    const double c = a / h;
    const double s = b / h;
    r_(j, j) = h;
    r_(j + 1, j) = 0.0;
    r_inv_diag_[j] = 1.0 / h;
    for (int k = j + 1; k < q - 1; ++k) {
      const double x = r_(j, k);
      const double w = r_(j + 1, k);
      r_(j, k) = c * x + s * w;
      r_(j + 1, k) = c * w - s * x;
    }
    double* qa = q_.col(j).data();
    double* qb = q_.col(j + 1).data();
    for (int i = 0; i < n_; ++i) {
      const double x = qa[i];
      const double w = qb[i];
      qa[i] = c * x + s * w;
      qb[i] = c * w - s * x;
    }
  }
  --q_count_;
  ++updates_since_fresh_;
}

// Minimizer of 1/2|y|^2 + c'y on {g_a' y = gamma_a, a active} and its multipliers, straight from
// the factorization: with v = R^-T gamma_a + Q1' c,  y = -c + Q1 v  and  lambda_a = -R^-1 v.
// Used after a warm start and to remove the drift of the incremental updates at the end.
void DualActiveSetQp::solve_equality(ConstVecRef gamma) {
  const int q = q_count_;
  y_ = -c_;
  if (q == 0) return;
  for (int k = 0; k < q; ++k) d_[k] = gamma[active_[k]];
  upper_transpose_solve(r_, r_inv_diag_, d_, q);
  const auto q1 = q_.leftCols(q);
  d_.head(q).noalias() += q1.transpose() * c_;
  y_.noalias() += q1 * d_.head(q);
  lambda_active_.head(q) = -d_.head(q);
  upper_solve(r_, r_inv_diag_, lambda_active_.data(), q);
}

void DualActiveSetQp::start_from(IndexSpan warm, ConstVecRef gamma) {
  int n_warm = 0;
  if (warm.data != nullptr) {
    for (int k = 0; k < warm.size; ++k) {
      const int row = warm.data[k];
      if (row < 0 || row >= m_ || in_warm_[row]) continue;
      in_warm_[row] = 1;
      warm_rows_[n_warm++] = row;
    }
  }

  if (n_warm == 0 || updates_since_fresh_ > kRefreshAfterUpdates) {
    clear_active();
  } else {
    // Keep what the previous solve factored: dropping from the back first makes each drop
    // rotate only the columns that stay.
    for (int pos = q_count_ - 1; pos >= 0; --pos) {
      if (!in_warm_[active_[pos]]) drop(pos);
    }
  }
  for (int k = 0; k < n_warm; ++k) {
    const int row = warm_rows_[k];
    in_warm_[row] = 0;
    if (in_active_[row] || q_count_ == n_) continue;
    const double z_norm = project(row);
    if (z_norm > settings_.dependency_tol * row_norm_[row]) append(row, z_norm, 0.0);
  }

  // The dual method must start from a dual-feasible point: drop the most negative multiplier
  // (scaled to unit row norm) until none is left.
  for (;;) {
    solve_equality(gamma);
    int worst = -1;
    double worst_value = 0.0;
    for (int k = 0; k < q_count_; ++k) {
      const double v = lambda_active_[k] * row_norm_[active_[k]];
      if (v < worst_value) {
        worst_value = v;
        worst = k;
      }
    }
    if (worst < 0) break;
    drop(worst);
  }
  warm_start_rows_ = q_count_;
}

int DualActiveSetQp::most_violated(ConstVecRef gamma) const {
  const double tol = settings_.feasibility_tol;
  int best = -1;
  double best_value = 0.0;
  for (int i = 0; i < m_; ++i) {
    const double s = slack_[i];
    // A NaN slack (inf - inf after an overflow of the iterate) compares false with every
    // threshold: without this test such a row would pass as satisfied and the solve report
    // optimal with a meaningless point.
    if (std::isnan(s)) return kBreakdown;
    if (s > tol * std::max(1.0, std::abs(gamma[i])) && !in_active_[i]) {
      // Distance to the violated half-space in the H metric: the row that is "furthest"
      // from the iterate regardless of how the row is scaled.
      const double v = s * inv_row_norm_[i];
      if (v > best_value) {
        best_value = v;
        best = i;
      }
    }
  }
  return best;
}

QpStatus DualActiveSetQp::main_loop(ConstVecRef gamma) {
  const int max_it = settings_.max_iterations;
  const double dep_tol = settings_.dependency_tol;
  bool exact = true;  // y_ and lambda_active_ come straight from solve_equality()
  for (;;) {
    slack_.noalias() = gt_.transpose() * y_;
    slack_ -= gamma;
    const int p = most_violated(gamma);
    if (p == kBreakdown) return QpStatus::kNumericalFailure;
    if (p < 0) {
      if (exact) return QpStatus::kOptimal;
      // Replace the incrementally updated iterate by the exact solution on the final active
      // set, then check feasibility again on that point.
      solve_equality(gamma);
      for (int k = 0; k < q_count_; ++k) lambda_active_[k] = std::max(lambda_active_[k], 0.0);
      exact = true;
      continue;
    }
    exact = false;

    const double norm_p = row_norm_[p];
    double lambda_p = 0.0;
    for (;;) {
      if (iterations_ >= max_it) {
        partial_row_ = p;
        partial_multiplier_ = lambda_p;
        return QpStatus::kIterationLimit;
      }
      const int q = q_count_;
      double z_norm = project(p);  // also leaves d_ = Q1' g_p for the dual step
      if (q == n_) z_norm = 0.0;   // a full basis spans every row: only rounding is left
      const bool dependent = z_norm <= dep_tol * norm_p;
      r_step_.head(q) = d_.head(q);
      upper_solve(r_, r_inv_diag_, r_step_.data(), q);

      // Largest step that keeps every active multiplier >= 0. When g_p is (numerically) in
      // the span of the active rows, coefficients at rounding level are not taken as
      // positive: they would give a meaningless, huge dual step.
      int block = -1;
      double t_dual = kInf;
      for (int k = 0; k < q; ++k) {
        const double rk = r_step_[k];
        const double floor = dependent ? dep_tol * norm_p * inv_row_norm_[active_[k]] : 0.0;
        if (rk > floor) {
          const double t = lambda_active_[k] / rk;
          if (t < t_dual) {
            t_dual = t;
            block = k;
          }
        }
      }

      if (dependent) {
        // g_p is a non-positive combination of active rows while row p is violated: by
        // Farkas' lemma no point satisfies the rows in the active set and row p together.
        if (block < 0) {
          partial_row_ = p;
          partial_multiplier_ = lambda_p;
          return QpStatus::kInfeasible;
        }
        lambda_active_.head(q).noalias() -= t_dual * r_step_.head(q);
        lambda_p += t_dual;
        drop(block);
        ++iterations_;
        continue;
      }

      const double violation = gt_.col(p).dot(y_) - gamma[p];
      const double t_primal = std::max(violation, 0.0) / (z_norm * z_norm);
      if (t_primal <= t_dual) {
        y_.noalias() -= t_primal * z_;
        lambda_active_.head(q).noalias() -= t_primal * r_step_.head(q);
        append(p, z_norm, lambda_p + t_primal);
        ++iterations_;
        break;
      }
      y_.noalias() -= t_dual * z_;
      lambda_active_.head(q).noalias() -= t_dual * r_step_.head(q);
      lambda_p += t_dual;
      drop(block);
      ++iterations_;
    }
  }
}

QpStatus DualActiveSetQp::solve(ConstVecRef h, ConstVecRef gamma, IndexSpan warm) {
  iterations_ = 0;
  warm_start_rows_ = 0;
  partial_row_ = -1;
  partial_multiplier_ = 0.0;
  if (!set_up_) return reject(QpStatus::kNotSetUp);
  if (h.size() != n_ || gamma.size() != m_ || !h.allFinite() || !gamma.allFinite())
    return reject(QpStatus::kInvalidInput);
  c_ = h;
  lower_solve(l_, l_inv_diag_, c_.data(), n_);
  start_from(warm, gamma);
  return finish(main_loop(gamma));
}

QpStatus DualActiveSetQp::finish(QpStatus s) {
  u_ = y_;
  lower_transpose_solve(lt_, l_inv_diag_, u_.data(), n_);
  // Finite data can still overflow (h or gamma near DBL_MAX): an optimal status is only ever
  // reported with a finite point.
  if (s == QpStatus::kOptimal && !u_.allFinite()) s = QpStatus::kNumericalFailure;
  status_ = s;
  lambda_.setZero();
  const int q = q_count_;
  for (int k = 0; k < q; ++k) {
    lambda_[active_[k]] = lambda_active_[k];
    sorted_active_[k] = active_[k];
  }
  // The row being added when the loop stopped carries its partial multiplier, so that the
  // reported pair still satisfies stationarity.
  if (partial_row_ >= 0) lambda_[partial_row_] = partial_multiplier_;
  std::sort(sorted_active_.begin(), sorted_active_.begin() + q);
  reported_active_ = q;
  objective_ = 0.5 * y_.squaredNorm() + c_.dot(y_);
  return s;
}

QpStatus DualActiveSetQp::reject(QpStatus s) {
  status_ = s;
  u_.setZero();
  lambda_.setZero();
  reported_active_ = 0;
  objective_ = 0.0;
  return s;
}

}  // namespace epc
