#pragma once
// Dense dual active-set QP solver (Goldfarb-Idnani) for the MPC problem of report eq. 2.30,
//
//     min  1/2 U'HU + h'U   s.t.  Gamma U <= gamma,
//
// with H and Gamma fixed per database (setup) and h, gamma new every tick (solve). The method,
// its factorization updates and its tolerances are described in docs/qp_solver.md.
#include <vector>

#include "epc/qp/status.hpp"
#include "epc/types.hpp"

namespace epc {

/// Dense dual active-set solver (Goldfarb-Idnani) for  min 1/2 U'HU + h'U  s.t. Gamma U <= gamma.
///
/// Works in the variable y = L'U (H = LL'), where the Hessian is the identity and row i of the
/// constraints is the precomputed vector g_i = L^-1 Gamma_i'. The active rows are kept as a
/// QR factorization  [g_a1 ... g_aq] = Q1 R  (Q1: n x q orthonormal, R: q x q upper triangular),
/// updated with Gram-Schmidt plus reorthogonalization on add and Givens rotations on drop; in the
/// terms of Goldfarb-Idnani, J1 = L^-T Q1 and J2 J2' = H^-1 - J1 J1'.
///
/// After setup() nothing allocates, throws or aborts; every failure is a QpStatus.
/// Not thread-safe: one instance per thread.
class DualActiveSetQp {
 public:
  /// Workspace for n variables and m rows (negative sizes are taken as 0); allocates everything
  /// here, once: O(n^2 + n m) doubles.
  explicit DualActiveSetQp(int n, int m, const QpSettings& settings = {});

  /// H (n x n) symmetric positive definite, Gamma (m x n). Factors H once (Cholesky of the
  /// symmetric part (H + H')/2, which defines the same objective) and stores L^-1 Gamma'.
  /// Returns false, and every later solve answers kNotSetUp, if a size is wrong, an entry is
  /// non-finite or H is not numerically positive definite (a Cholesky pivot below
  /// 4 n eps max_i H_ii). Costs O(n^3 + m n^2). Does not allocate.
  bool setup(ConstMatRef H, ConstMatRef Gamma);

  /// Forgets the setup: later solves answer kNotSetUp until setup() succeeds again.
  void reset();

  /// h (n), gamma (m). warm: rows to start from (e.g. the previous tick's active set). Rows that
  /// are out of range, repeated or linearly dependent on earlier ones are skipped; then rows
  /// whose equality-constrained multiplier is negative are dropped one at a time, most negative
  /// first, so that the main loop starts dual feasible. When warm shares rows with the active
  /// set of the previous solve, that factorization is updated instead of rebuilt.
  /// Results go to solution(), multipliers(), active_set(), objective(). Non-finite or wrongly
  /// sized h/gamma -> kInvalidInput. Does not allocate.
  QpStatus solve(ConstVecRef h, ConstVecRef gamma, IndexSpan warm = {});

  /// U (n) of the last solve: the optimum for kOptimal, the last (dual feasible) iterate for
  /// kInfeasible and kIterationLimit, zero for kInvalidInput and kNotSetUp.
  const Vec& solution() const { return u_; }
  /// lambda (m): zero on inactive rows, >= 0 on active rows; H U + h + Gamma' lambda = 0 at
  /// solution(). For kInfeasible and kIterationLimit the row that was being added also carries
  /// its partial multiplier (it is not in active_set()), so stationarity holds for the iterate.
  const Vec& multipliers() const { return lambda_; }
  /// Active rows of the last solve, sorted ascending, linearly independent (at most n rows).
  /// The view is valid until the next setup() or solve().
  IndexSpan active_set() const { return IndexSpan{sorted_active_.data(), reported_active_}; }
  /// Add and drop steps of the main loop in the last solve (the warm-start factorization and
  /// its multiplier-sign drops are not counted).
  int iterations() const { return iterations_; }
  /// Rows of `warm` that were still active when the main loop started.
  int warm_start_rows() const { return warm_start_rows_; }
  /// 1/2 U'HU + h'U at solution().
  double objective() const { return objective_; }
  QpStatus status() const { return status_; }
  int n() const { return n_; }
  int m() const { return m_; }
  bool is_set_up() const { return set_up_; }
  const QpSettings& settings() const { return settings_; }

 private:
  void clear_active();
  double project(int row);
  void append(int row, double z_norm, double multiplier);
  void drop(int pos);
  void solve_equality(ConstVecRef gamma);
  void start_from(IndexSpan warm, ConstVecRef gamma);
  QpStatus main_loop(ConstVecRef gamma);
  /// Row with the largest scaled violation, -1 when none, kBreakdown when a slack is NaN.
  int most_violated(ConstVecRef gamma) const;
  static constexpr int kBreakdown = -2;
  QpStatus finish(QpStatus s);
  QpStatus reject(QpStatus s);

  int n_;
  int m_;
  QpSettings settings_;
  bool set_up_ = false;

  Mat l_;                    // n x n, lower Cholesky factor of (H + H')/2
  Mat lt_;                   // n x n, L' (stored so that U = L^-T y runs over contiguous columns)
  Vec l_inv_diag_;           // n, 1 / L_jj
  Mat gt_;                   // n x m, column i = g_i = L^-1 Gamma_i'
  Vec row_norm_;             // m, ||g_i||
  Vec inv_row_norm_;         // m, 1/||g_i|| (1 for zero rows), scales violations for row selection
  Mat q_;                    // n x n, first q columns: orthonormal basis Q1 of the active g_i
  Mat r_;                    // n x n, top-left q x q upper-triangular R with Q1 R = [g_a1 ... g_aq]
  Vec r_inv_diag_;           // n, 1 / R_jj of the first q columns
  std::vector<int> active_;  // n, active rows in factorization order
  Vec lambda_active_;        // n, their multipliers
  std::vector<unsigned char> in_active_;  // m, row i is in active_
  std::vector<unsigned char> in_warm_;    // m, scratch for de-duplicating warm rows
  std::vector<int> warm_rows_;            // m, de-duplicated warm rows
  std::vector<int> sorted_active_;        // n, reported active set
  int q_count_ = 0;
  int reported_active_ = 0;
  int updates_since_fresh_ = 0;
  int partial_row_ = -1;  // row being added when the main loop stopped early
  double partial_multiplier_ = 0.0;

  Vec c_;       // n, L^-1 h
  Vec y_;       // n, iterate in y = L'U
  Vec slack_;   // m, Gamma U - gamma
  Vec d_;       // n, Q1' g_p, and right-hand sides of the triangular solves
  Vec e_;       // n, reorthogonalization coefficients
  Vec z_;       // n, primal step direction (I - Q1 Q1') g_p
  Vec r_step_;  // n, dual step direction R^-1 Q1' g_p

  Vec u_;       // n
  Vec lambda_;  // m
  int iterations_ = 0;
  int warm_start_rows_ = 0;
  double objective_ = 0.0;
  QpStatus status_ = QpStatus::kNotSetUp;
};

}  // namespace epc
