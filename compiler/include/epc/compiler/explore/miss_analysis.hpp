#pragma once
// Why a database did not answer a tick, in terms a user can act on: for every block that
// missed, the stored controller of its table that comes closest to applying at the tick's
// parameters, and which of its KKT conditions fail there, by how much, named by the row
// metadata the artifact keeps (ConstraintRow: side, step, box variable and sign).
//
// The conditions are those the runtime query checks (report eq. 2.31-2.32, in the compact
// form of parametric_qp.hpp), here evaluated on every row instead of stopping at the first
// failure. For block b at parameters (theta, g) and an oriented controller with active rows a:
//
//   s        = Gamma U_unc - gamma                     slack of the unconstrained optimum
//   lambda_a = M_a s_a                                 its multipliers
//   dual     d_i = -lambda_i            (i in a)       violated when d_i > tol.dual
//   primal   p_j = s_j - (G_ja lambda_a)  (j not in a) = Gamma_j U - gamma_j, U the law's plan;
//                                                      violated when p_j > tol.primal
//   worst    = max over all d_i and p_j                <= tol exactly when the law is optimal
//
// The nearest controller minimizes `worst` over the table (ties: the lowest oriented id). A
// primal violation says the plan of that controller would break row j (the row should have
// been active: e.g. the reference asks for more acceleration than the input bound); a dual one
// says the row should have been released (e.g. the vehicle is back inside a velocity bound the
// controller still pushes against). Units are those of the row (m/s for a velocity row, m/s^2
// for an acceleration input) for primal amounts and of the multiplier for dual ones.
//
// Offline only: every call allocates; nothing here is on the runtime's query path, which
// stays untouched (the analysis reads the database through its public const API).
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "epc/control/parametric_qp.hpp"
#include "epc/db/database.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// One failed condition of a stored controller at one parameter.
struct RowViolation {
  int row = -1;         ///< global row of Gamma (eq. 2.30): the mx state rows, then the mu inputs
  bool dual = false;    ///< true: active row with a negative multiplier; false: inactive row
  double amount = 0.0;  ///< d_i or p_j (above), > its tolerance
};

/// How far one oriented controller of a block's table is from applying at one parameter.
struct ControllerViolation {
  int block = -1;
  int table = -1;
  int controller = -1;  ///< oriented controller (Database::controller); -1: the table is empty
  /// max over the conditions (above); -infinity for a block without rows, +infinity when the
  /// table is empty.
  double worst = std::numeric_limits<double>::infinity();
  std::vector<int> active;         ///< its active rows, global, in law order
  std::vector<RowViolation> rows;  ///< failed conditions, largest amount first
  bool applies(const KktTolerances& tol) const;
};

/// The share of a bound a quantity uses: value / bound on the side it points to (1 = on the
/// bound, above 1 = beyond it). `axis` is -1 and ratio NaN when nothing bounds it.
struct BoundUse {
  double ratio = std::numeric_limits<double>::quiet_NaN();
  int axis = -1;       ///< which component gave the largest ratio
  double value = 0.0;  ///< that component (m/s, m/s^2, or N for the full-state thrust)
  double bound = 0.0;  ///< its bound on that side
  bool bounded() const { return axis >= 0; }
};

/// The miss explanation of one tick that was not answered from the database.
struct MissRecord {
  int tick = 0;
  double t = 0.0;                       ///< s
  int status = 0;                       ///< QueryStatus as int (never kDatabase)
  double position_error = 0.0;          ///< |p - p_ref| [m], true position
  BoundUse velocity;                    ///< true velocity against the first-step velocity rows
  double reference_acceleration = 0.0;  ///< |a_ref| [m/s^2]
  BoundUse acceleration;                ///< the reference's need against the input bound
  /// One per block without an answer (ws.controllers()[b] == -1), in block order; empty for a
  /// rejected tick (its parameters were not usable) and for a tick whose every block answered
  /// but whose command had to be clipped into the input box (a last resort).
  std::vector<ControllerViolation> blocks;
};

class MissAnalysis {
 public:
  /// Names every row of `db`'s condensed problem. `db` must outlive this object. Allocates.
  explicit MissAnalysis(const Database& db, const KktTolerances& tolerances = {});

  const Database& database() const { return *db_; }
  const KktTolerances& tolerances() const { return tol_; }

  /// The conditions of oriented controller `controller` of block `block` at p (sizes of
  /// MpcParameters::nominal), every failed row listed. Allocates.
  ControllerViolation violation(int block, int controller, const MpcParameters& p) const;
  /// The controller of block `block`'s table with the smallest worst violation at p, with its
  /// failed rows. Allocates; O(controllers (na^2 + m na)) for the block.
  ControllerViolation nearest(int block, const MpcParameters& p) const;

  /// The velocity (3, world frame) against the first-step state box rows on states 3..5 (the
  /// velocity of the outer-loop and full-state models); unbounded for other models.
  BoundUse velocity_use(const Vec3& v) const;
  /// The reference acceleration (3) against the first-step input box: per axis for the
  /// outer loop (its inputs are accelerations); for the full-state model the vertical thrust
  /// m (a_z + g) it needs against the thrust input's upper bound; unbounded otherwise.
  BoundUse acceleration_use(const Vec3& a) const;

  /// "vx <= 1.65 at x_3", "ax >= -14.6 at u_0", "state row 2 at x_5" (nominal bounds).
  const std::string& row_name(int row) const { return names_[static_cast<std::size_t>(row)]; }
  /// The row without its step: "vx upper", "ax lower", "state row 2" (aggregation key).
  const std::string& row_kind(int row) const { return kinds_[static_cast<std::size_t>(row)]; }
  /// Step of the row: k of x_k (1..N) for a state row, of u_k (0..N-1) for an input row.
  int row_step(int row) const;

 private:
  // Worst violation of one controller on a prepared workspace; rows listed when `out`.
  double evaluate(int block, int controller, const LawWorkspace& ws, std::vector<int>& rows,
                  Vec& lambda, Vec& primal, std::vector<char>& mask,
                  ControllerViolation* out) const;

  const Database* db_;
  KktTolerances tol_;
  std::vector<std::string> names_, kinds_;
};

}  // namespace epc::compiler
