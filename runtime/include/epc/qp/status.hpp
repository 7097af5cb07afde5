#pragma once
// Exit statuses and settings shared by the runtime QP solvers.

namespace epc {

/// Outcome of one QP solve. The numeric values are stable: they are stored in logs and
/// artifacts, so new statuses are only ever appended.
enum class QpStatus : int {
  kOptimal = 0,         ///< KKT point found; solution, multipliers and active set are valid.
  kInfeasible = 1,      ///< A violated row is a non-positive combination of active rows.
  kIterationLimit = 2,  ///< max_iterations add/drop steps spent; the iterate is dual feasible only.
  kInvalidInput = 3,    ///< Wrong vector size or a non-finite entry in h or gamma.
  kNotSetUp = 4,        ///< setup() was never called or it rejected its data.
  /// The arithmetic broke down (an overflow to inf or NaN in an iterate, from finite but
  /// huge data) or the answer failed its own KKT verification; nothing of it is usable.
  kNumericalFailure = 5,
};

/// Static, human-readable name of a status ("optimal", "infeasible", ...). Never null.
const char* to_string(QpStatus s);

/// Tolerances and limits of DualActiveSetQp. All are read at construction and copied.
struct QpSettings {
  /// Bound on add/drop steps of the main loop in one solve (the warm-start factorization
  /// is not counted). Must be >= 0; 0 accepts only an already optimal warm start.
  int max_iterations = 500;
  /// Row i counts as violated when  Gamma_i U - gamma_i > feasibility_tol * max(1, |gamma_i|).
  /// The max(1, |gamma_i|) keeps the test above the rounding of Gamma_i U for rows with large
  /// bounds; for |gamma_i| <= 1 it is the plain absolute tolerance.
  double feasibility_tol = 1e-9;
  /// A row is linearly dependent on the active rows when the part of L^-1 Gamma_i' orthogonal
  /// to their span is at most dependency_tol times its norm (sine of the angle in the
  /// H^-1 metric). Rows found dependent are never added, which keeps the active set
  /// independent.
  double dependency_tol = 1e-12;
};

}  // namespace epc
