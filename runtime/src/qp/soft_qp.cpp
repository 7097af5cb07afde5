#include "epc/qp/soft_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace epc {
namespace {
int clamp_soft(int n_soft, int m) {
  return std::min(std::max(n_soft, 0), std::max(m, 0));
}
}  // namespace

SoftConstrainedQp::SoftConstrainedQp(int n, int m, int n_soft, const QpSettings& settings)
    : n_(std::max(n, 0)),
      m_(std::max(m, 0)),
      n_soft_(clamp_soft(n_soft, m)),
      qp_(n_ + n_soft_, m_, settings),
      h_aug_(Mat::Zero(n_ + n_soft_, n_ + n_soft_)),
      gamma_aug_(Mat::Zero(m_, n_ + n_soft_)),
      lin_aug_(Vec::Zero(n_ + n_soft_)),
      is_soft_(static_cast<std::size_t>(m_), 0),
      residual_(Vec::Zero(m_)),
      stationarity_(Vec::Zero(n_ + n_soft_)),
      product_(Vec::Zero(n_ + n_soft_)) {}

bool SoftConstrainedQp::setup(ConstMatRef H, ConstMatRef Gamma, IndexSpan soft_rows,
                              ConstVecRef slack_weight) {
  set_up_ = false;
  status_ = QpStatus::kNotSetUp;
  qp_.reset();
  if (H.rows() != n_ || H.cols() != n_ || Gamma.rows() != m_ || Gamma.cols() != n_) return false;
  if (soft_rows.size != n_soft_ || slack_weight.size() != n_soft_) return false;
  if (n_soft_ > 0 && soft_rows.data == nullptr) return false;
  std::fill(is_soft_.begin(), is_soft_.end(), static_cast<unsigned char>(0));
  for (int j = 0; j < n_soft_; ++j) {
    const int row = soft_rows[j];
    const double w = slack_weight[j];
    if (row < 0 || row >= m_ || is_soft_[row] || !(w > 0.0) || !std::isfinite(w)) return false;
    is_soft_[row] = 1;
  }

  h_aug_.setZero();
  h_aug_.topLeftCorner(n_, n_) = H;
  gamma_aug_.setZero();
  gamma_aug_.leftCols(n_) = Gamma;
  for (int j = 0; j < n_soft_; ++j) {
    h_aug_(n_ + j, n_ + j) = slack_weight[j];
    gamma_aug_(soft_rows[j], n_ + j) = -1.0;
  }
  set_up_ = qp_.setup(h_aug_, gamma_aug_);
  return set_up_;
}

QpStatus SoftConstrainedQp::solve(ConstVecRef h, ConstVecRef gamma, IndexSpan warm) {
  solve_unverified(h, gamma, warm);
  if (status_ == QpStatus::kOptimal) verify_solution(gamma);
  return status_;
}

QpStatus SoftConstrainedQp::solve_unverified(ConstVecRef h, ConstVecRef gamma, IndexSpan warm) {
  // Rejections go through the inner solver too, so that its results are cleared the same way.
  if (!set_up_ || h.size() != n_) {
    status_ = qp_.solve(lin_aug_.head(0), gamma, warm);
    return status_;
  }
  lin_aug_.head(n_) = h;
  status_ = qp_.solve(lin_aug_, gamma, warm);
  return status_;
}

bool SoftConstrainedQp::verify_solution(ConstVecRef gamma) {
  if (status_ != QpStatus::kOptimal) return false;
  if (gamma.size() != m_ || !verify(gamma)) {
    status_ = QpStatus::kNumericalFailure;
    return false;
  }
  return true;
}

// The KKT conditions of the augmented problem at the reported point, from the original data
// (not the factorization the solver iterated on), so that an answer the arithmetic corrupted
// -- finite data near DBL_MAX, or rounding that swamps the tolerances -- is never reported as
// optimal. The tolerances are the solver's feasibility tolerance plus the rounding each product
// can carry (16 (n + n_soft) eps times the magnitudes it sums), so a sound answer always passes.
bool SoftConstrainedQp::verify(ConstVecRef gamma) {
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  const Vec& z = qp_.solution();
  const Vec& lambda = qp_.multipliers();
  const int na = n_ + n_soft_;
  const double tol = qp_.settings().feasibility_tol;
  const double rounding = 16.0 * (na + 1) * kEps;
  residual_.noalias() = gamma_aug_ * z;
  residual_ -= gamma;
  for (int i = 0; i < m_; ++i) {
    const double size = gamma_aug_.row(i).cwiseAbs().dot(z.cwiseAbs());
    // Written so that a NaN fails: !(x <= limit).
    if (!(residual_[i] <= tol * std::max(1.0, std::abs(gamma[i])) + rounding * size)) return false;
    if (!(lambda[i] >= 0.0) || !std::isfinite(lambda[i])) return false;
  }
  // Stationarity: H_aug z + lin + Gamma_aug' lambda = 0 up to the rounding of its three terms.
  if (na == 0) return true;
  product_.noalias() = gamma_aug_.transpose() * lambda;
  stationarity_.noalias() = h_aug_ * z;
  const double scale = 1.0 + stationarity_.cwiseAbs().maxCoeff() + product_.cwiseAbs().maxCoeff() +
                       lin_aug_.cwiseAbs().maxCoeff();
  stationarity_ += lin_aug_ + product_;
  return stationarity_.cwiseAbs().maxCoeff() <= 1e-7 * scale;
}

}  // namespace epc
