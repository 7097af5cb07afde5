#pragma once
// The content of a controller database as flat arrays: what the compiler produces,
// what the artifact stores (schema/) and what the runtime's Database is built from.
// Each array maps one-to-one onto a dataset of the artifact.
//
// Controllers live in tables, one per class of identical independent blocks of the
// condensed QP (architecture notes, "Decomposition"). A table's entries are active
// sets in the block's local row numbering together with M_a = (Gamma_a H^-1 Gamma_a')^-1.
// When the block is sign-symmetric (every row has a mirror row with the opposite
// coefficients), entry e stands for two oriented controllers: o = 2e (the rows as
// stored) and o = 2e + 1 (every row replaced by its mirror; same M_a). Otherwise o = e.
// Visits, importance, transitions Phi and the Markov ordering Omega are over oriented
// controllers.
#include <cstdint>
#include <string>
#include <vector>

#include "epc/dynamics/vehicle.hpp"
#include "epc/mpc/problem.hpp"

namespace epc {

struct ControllerTableData {
  /// Rows of the block class in its local numbering; every active row is < table_rows.
  int32_t table_rows = 0;
  /// Decision variables of the block class.
  int32_t table_vars = 0;
  /// table_rows entries (mirror[i] = the row with the opposite coefficients), or empty
  /// when the block is not sign-symmetric.
  std::vector<int32_t> mirror;

  /// Entry e has active rows active_rows[active_offsets[e] .. active_offsets[e+1]) (law
  /// order) and M_a in matrices[matrix_offsets[e] ..), na x na column-major.
  std::vector<int64_t> active_offsets{0};
  std::vector<int32_t> active_rows;
  std::vector<int64_t> matrix_offsets{0};
  std::vector<double> matrices;

  /// Where each entry was created: the stacked parameters theta (theta_size each) and
  /// bounds g (bound_size each) of that tick, the block instance (index into the
  /// database's blocks) and the orientation it was seen in.
  std::vector<double> witness_theta;
  std::vector<double> witness_bounds;
  std::vector<int32_t> witness_block;
  std::vector<int8_t> witness_mirrored;

  /// Per oriented controller.
  std::vector<int64_t> visits;
  std::vector<double> importance;

  /// Transition counts Phi between oriented controllers, as (from, to, count) sorted by
  /// (from, to), counts > 0.
  std::vector<int32_t> phi_from;
  std::vector<int32_t> phi_to;
  std::vector<int64_t> phi_count;

  /// Markov ordering Omega: the successors of oriented controller o are
  /// omega[omega_offsets[o] .. omega_offsets[o+1]), most frequent first.
  std::vector<int64_t> omega_offsets{0};
  std::vector<int32_t> omega;
  /// Cold-start order: every oriented controller, most visited first.
  std::vector<int32_t> cold_order;

  /// Default candidate budgets of the Markov query (docs/runtime.md, "The budget"), derived
  /// from the statistics above by derive_candidate_budgets (database.hpp): the checks per block
  /// and tick after a database answer (`candidate_budget`) and after a reset (`cold_budget`).
  /// 0 = not recorded (artifacts before schema 1.2): Database::create derives them.
  int32_t candidate_budget = 0;
  int32_t cold_budget = 0;

  int64_t entries() const { return static_cast<int64_t>(active_offsets.size()) - 1; }
  bool symmetric() const { return !mirror.empty(); }
  int64_t oriented() const { return symmetric() ? 2 * entries() : entries(); }
};

/// How the runtime falls back when no stored controller applies (eq. 2.36-2.37).
struct FallbackSpec {
  int horizon = 0;            ///< shorter horizon N~ (1..N)
  double slack_weight = 1e4;  ///< S on every state-row slack
  int max_iterations = 50;    ///< bound on QP add/drop steps per tick
};

/// Largest magnitude the query accepts in each parameter field (report eq. 2.28-2.30: r, c~,
/// uref, gx, gu), in the problem's SI units. A tick with an entry beyond its field's limit is
/// rejected like a non-finite one (QueryStatus::kRejectedInput): past about 1e9 the rounding of
/// the condensed products exceeds the KKT tolerances, so neither a stored law nor the fallback
/// can be trusted there. The defaults are far above anything a multirotor reaches (10 km of
/// position error, 10 km/s) and far below where the arithmetic degrades; +inf disables a limit.
struct ParameterLimits {
  double reference = 1e4;  ///< |r_k| entries (deviation from the current state)
  double c = 1e4;          ///< |c~| entries
  double uref = 1e4;       ///< |uref_k| entries
  double gx = 1e6;         ///< |gx| entries (state-row bounds in deviation coordinates)
  double gu = 1e6;         ///< |gu| entries (input-row bounds, at most the nominal ones)
};

struct DatabaseData {
  std::string name = "default";
  std::string model = "outer_loop";  ///< "outer_loop", "inner_loop" or "full_state"
  std::string vehicle_name;
  VehicleParams vehicle;
  MpcProblem problem;  ///< the MPC it was built for (must validate)
  FallbackSpec fallback;
  ParameterLimits limits;
  /// One table per block class, in the order decompose() numbers them.
  std::vector<ControllerTableData> tables;
  /// Build statistics, free-form but stable keys (exploration summary); not used by queries.
  std::vector<std::pair<std::string, double>> statistics;
};

}  // namespace epc
