#include "epc/qp/soft_qp.hpp"

#include <algorithm>
#include <cmath>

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
      is_soft_(static_cast<std::size_t>(m_), 0) {}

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
  // Rejections go through the inner solver too, so that its results are cleared the same way.
  if (!set_up_ || h.size() != n_) {
    status_ = qp_.solve(lin_aug_.head(0), gamma, warm);
    return status_;
  }
  lin_aug_.head(n_) = h;
  status_ = qp_.solve(lin_aug_, gamma, warm);
  return status_;
}

}  // namespace epc
