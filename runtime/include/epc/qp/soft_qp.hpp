#pragma once
// Soft-constrained MPC QP of report eq. 2.36-2.37: selected rows (typically the state rows)
// get a slack so that the problem stays feasible when the state leaves the safe set.
#include <vector>

#include "epc/qp/dual_active_set.hpp"
#include "epc/types.hpp"

namespace epc {

/// Soft-constrained QP: row soft_rows[j] of Gamma gets an unconstrained slack eps_j with penalty
/// 1/2 S_j eps_j^2,
///
///     min  1/2 U'HU + h'U + 1/2 eps' S eps
///     s.t. Gamma_i U - eps_j <= gamma_i   (i = soft_rows[j], soft rows)
///          Gamma_i U         <= gamma_i   (all other rows, e.g. input bounds).
///
/// Feasible whenever the hard rows are. At the optimum eps_j = lambda_i / S_j >= 0, so the
/// slack never tightens a row. Solved by DualActiveSetQp over the augmented variable
/// [U; eps] (n + n_soft); the augmented rows keep the numbering of Gamma (row i of the
/// augmented problem is row i of Gamma plus its slack column, if any), so active sets and warm
/// starts use plain Gamma row indices. Not thread-safe: one instance per thread.
class SoftConstrainedQp {
 public:
  /// Workspace for n inputs, m rows and n_soft slacks (0 <= n_soft <= m; out-of-range sizes are
  /// clamped). Allocates everything here, once.
  SoftConstrainedQp(int n, int m, int n_soft, const QpSettings& settings = {});

  /// H (n x n) SPD, Gamma (m x n), soft_rows: n_soft distinct row indices into Gamma,
  /// slack_weight: n_soft positive finite penalties S_j. Returns false (later solves answer
  /// kNotSetUp) on a wrong size, a repeated or out-of-range row, a non-positive weight or when
  /// the inner setup rejects H or Gamma. Does not allocate.
  bool setup(ConstMatRef H, ConstMatRef Gamma, IndexSpan soft_rows, ConstVecRef slack_weight);

  /// h (n), gamma (m); warm: Gamma row indices to start from (see DualActiveSetQp::solve).
  /// An optimal answer of the inner solver is verified against the original rows before it is
  /// reported (hard and soft rows feasible, multipliers finite and >= 0, stationarity residual
  /// small against the size of its terms); one that fails is kNumericalFailure. Does not
  /// allocate.
  QpStatus solve(ConstVecRef h, ConstVecRef gamma, IndexSpan warm = {});
  /// solve() without the verification: an optimal status is the inner solver's, unchecked.
  /// For a caller that verifies the answer in another way (the runtime query checks a stored
  /// controller of the same active set) and calls verify_solution() only when it does not.
  /// Does not allocate.
  QpStatus solve_unverified(ConstVecRef h, ConstVecRef gamma, IndexSpan warm = {});
  /// The verification of solve() on the last solution, for the gamma it was solved with: false
  /// (and status() becomes kNumericalFailure) when an optimal answer fails it, or when the last
  /// solve was not optimal. Does not allocate.
  bool verify_solution(ConstVecRef gamma);

  /// U (n) of the last solve. A view into the solver; valid until the next solve().
  Eigen::Ref<const Vec> solution() const { return qp_.solution().head(n_); }
  /// eps (n_soft), in the order of soft_rows. A view; valid until the next solve().
  Eigen::Ref<const Vec> slack() const { return qp_.solution().tail(n_soft_); }
  /// Multipliers (m) of the rows of Gamma.
  const Vec& multipliers() const { return qp_.multipliers(); }
  /// Active Gamma rows, sorted ascending, independent in the augmented problem (every soft row
  /// has its own slack column, so there can be up to n + n_soft of them).
  IndexSpan active_set() const { return qp_.active_set(); }
  int iterations() const { return qp_.iterations(); }
  int warm_start_rows() const { return qp_.warm_start_rows(); }
  QpStatus status() const { return status_; }
  /// 1/2 U'HU + h'U + 1/2 eps' S eps at the solution.
  double objective() const { return qp_.objective(); }
  int n() const { return n_; }
  int m() const { return m_; }
  int n_soft() const { return n_soft_; }
  /// The inner solver, e.g. for its settings or the augmented solution [U; eps].
  const DualActiveSetQp& augmented() const { return qp_; }

 private:
  int n_;
  int m_;
  int n_soft_;
  DualActiveSetQp qp_;
  Mat h_aug_;                           // (n + n_soft)^2, blkdiag(H, S)
  Mat gamma_aug_;                       // m x (n + n_soft), [Gamma, -E]
  Vec lin_aug_;                         // n + n_soft, [h; 0]
  std::vector<unsigned char> is_soft_;  // m, scratch for the distinctness check
  Vec residual_;                        // m, Gamma_aug z - gamma
  Vec stationarity_;                    // n + n_soft, H_aug z + lin + Gamma_aug' lambda
  Vec product_;                         // n + n_soft, Gamma_aug' lambda
  bool set_up_ = false;
  QpStatus status_ = QpStatus::kNotSetUp;

  bool verify(ConstVecRef gamma);
};

}  // namespace epc
