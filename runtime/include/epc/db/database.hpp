#pragma once
// The immutable controller database the runtime queries. Built once (from the
// compiler's output or a loaded artifact), then shared read-only by any number of
// control threads, each with its own QueryWorkspace (query.hpp).
//
// Built from DatabaseData: the condensed problem, its independent blocks, one
// ParametricQp per block (the shared per-database caches of the compact form), the
// tables of controllers, and the soft-constrained fallback problem of eq. 2.36-2.37.
#include <memory>
#include <string>
#include <vector>

#include "epc/control/affine_law.hpp"
#include "epc/control/parametric_qp.hpp"
#include "epc/db/blocks.hpp"
#include "epc/db/database_data.hpp"
#include "epc/db/table_checks.hpp"
#include "epc/mpc/condensed.hpp"

namespace epc {

struct DatabaseOptions {
  /// Also form the report's cached E matrices of every oriented controller of every block
  /// (needed only for LawForm::kEForm; costs O(n^2) doubles per controller and block).
  bool eform_cache = false;
};

/// The fallback problem: the first N~ steps of the MPC with soft state rows, decomposed
/// into its own blocks, and the index maps that cut its parameters out of the full ones.
struct FallbackProblem {
  MpcProblem problem;
  std::unique_ptr<CondensedMpc> mpc;
  BlockStructure blocks;
  std::vector<ParametricQp> block_qps;
  std::vector<std::vector<int>> soft_rows;  ///< per block: local rows that are state rows
  std::vector<int> theta_index;             ///< theta_f(i) = theta(theta_index[i])
  std::vector<int> bound_index;             ///< g_f(i) = g(bound_index[i])
  /// For each input u_0[i] (0..nu-1), the fallback block that holds it.
  std::vector<int> block_of_first_input;
};

/// An oriented controller as the query sees it: its table entry, whether it is the mirror
/// image, and views of its rows (table-local) and M_a.
struct ControllerView {
  int entry = -1;
  bool mirrored = false;
  IndexSpan rows;             ///< as stored (apply `mirror` when mirrored)
  const double* M = nullptr;  ///< na x na, column-major
};

/// Share of the recorded transitions the default budget of a table finds within it
/// (derive_candidate_budgets).
inline constexpr double kBudgetCoverage = 0.999;

/// The Markov-derived candidate budgets of one table (docs/runtime.md, "The budget").
struct CandidateBudget {
  /// Checks per block after a tick with a database answer: the fewest K such that, over the
  /// transitions j -> i counted in Phi (each weighted by its count), the share whose successor
  /// i is among the first K candidates the query tries after j (Omega(j), then the cold order)
  /// is at least `coverage`. Without transitions, the same over the visits in the cold order.
  int markov = 1;
  /// Checks per block after a reset (no previous controller), down the cold order: the same
  /// count, so that the first tick after a reset is bounded like any other (measured against
  /// other counts in docs/RESULTS.md, "The bounded tick").
  int cold = 1;
  double markov_share = 0.0;  ///< share of the transitions `markov` reaches (>= coverage, or 1)
  double cold_share = 0.0;    ///< share of the visits the first `cold` of the cold order hold
};

/// Both budgets of `tb` from its Phi, Omega, cold order and visits; each at least 1 and at most
/// the table's oriented controllers (1 for an empty table). Allocates.
CandidateBudget derive_candidate_budgets(const ControllerTableData& tb,
                                         double coverage = kBudgetCoverage);

/// Records derive_candidate_budgets in every table of `data` (candidate_budget, cold_budget), so
/// that the artifact written from it carries the budgets it is queried with. Allocates.
void record_candidate_budgets(DatabaseData& data);

/// The controllers of one table laid out for the query (docs/runtime.md, "Layout"): one record
/// per oriented controller, records placed in chains along the Markov ordering (from the most
/// visited controller not yet placed, each followed by its most frequent unplaced successor), so
/// that the likely next candidates of a tick lie next to each other and a check reads two short
/// contiguous records instead of six arrays.
///   ints[head[o] ..]: na, n_succ, m, then the active rows (mirrored already for o = 2e + 1),
///                     then the successors Omega(o)
///   mats[m ..]:       M_a (na x na, column-major; a copy of the entry's, bitwise)
struct PackedTable {
  std::vector<int32_t> head;  ///< per oriented controller: its record in `ints`
  std::vector<int32_t> ints;
  std::vector<double> mats;
  std::vector<int32_t> order;  ///< oriented controllers in record order
};

class Database {
 public:
  /// Validates `data` (problem, block structure, every table array) and builds the caches.
  /// Returns nullptr and a message naming the bad field when anything is inconsistent.
  /// Allocates.
  static std::unique_ptr<Database> create(DatabaseData data, std::string* error,
                                          const DatabaseOptions& options = {});

  const DatabaseData& data() const { return data_; }
  const CondensedMpc& mpc() const { return *mpc_; }
  const BlockStructure& blocks() const { return blocks_; }
  const ParametricQp& block_qp(int b) const { return block_qps_[static_cast<std::size_t>(b)]; }
  const ControllerTableData& table(int t) const {
    return data_.tables[static_cast<std::size_t>(t)];
  }
  const FallbackProblem& fallback() const { return fallback_; }
  const ParameterLayout& layout() const { return layout_; }
  std::uint64_t hash() const { return hash_; }
  bool has_eform_cache() const { return !eform_.empty(); }

  /// Oriented controller o of table t (0 <= o < oriented()). Does not allocate.
  ControllerView controller(int t, int o) const;
  /// Cached E-form law of oriented controller o on block b (requires eform_cache).
  const EFormLaw& eform(int b, int o) const;
  /// Oriented controllers of table t by decreasing importance (the scan order of Alg. 1).
  const std::vector<int>& importance_order(int t) const {
    return importance_order_[static_cast<std::size_t>(t)];
  }
  /// First-step input (nu) held when nothing better is available: the model's hover input,
  /// clipped to the input box of u_0.
  const Vec& safe_input() const { return safe_input_; }
  /// Box bounds of u_0 (nu each; +-inf where the problem has no box row).
  const Vec& input_lower() const { return input_lower_; }
  const Vec& input_upper() const { return input_upper_; }
  /// Total number of oriented controllers over all tables.
  long controllers() const;

  /// Default checks per block of the Markov query on table t after a database answer and
  /// after a reset: the artifact's recorded budgets (ControllerTableData::candidate_budget,
  /// cold_budget), or where it records none, derive_candidate_budgets. Each >= 1.
  int candidate_budget(int t) const { return budget_[static_cast<std::size_t>(t)].markov; }
  int cold_budget(int t) const { return budget_[static_cast<std::size_t>(t)].cold; }
  /// The budgets of table t as derived from its statistics (what an artifact without recorded
  /// budgets gets), with the shares they reach.
  const CandidateBudget& derived_budget(int t) const {
    return derived_budget_[static_cast<std::size_t>(t)];
  }
  /// Table t's controllers as the query reads them.
  const PackedTable& packed(int t) const { return packed_[static_cast<std::size_t>(t)]; }
  /// The oriented controller of table t whose active rows are exactly `sorted_rows` (ascending,
  /// table-local, as DualActiveSetQp::active_set() reports them), or -1. Does not allocate.
  int find_controller(int t, IndexSpan sorted_rows) const;

 private:
  Database() = default;
  std::string build(const DatabaseOptions& options);

  DatabaseData data_;
  std::unique_ptr<CondensedMpc> mpc_;
  BlockStructure blocks_;
  std::vector<ParametricQp> block_qps_;
  ParameterLayout layout_;
  std::uint64_t hash_ = 0;
  FallbackProblem fallback_;
  std::vector<std::vector<int>> importance_order_;
  std::vector<std::vector<EFormLaw>> eform_;              // [block][oriented]
  std::vector<CandidateBudget> budget_, derived_budget_;  // per table
  // Per table: the sorted rows of every oriented controller (flat, with offsets) and an
  // open-addressing hash of them (find_controller): slot -> oriented id, -1 empty.
  struct SetIndex {
    std::vector<int> rows;
    std::vector<int64_t> offsets;
    std::vector<int> slots;
  };
  std::vector<SetIndex> set_index_;
  std::vector<PackedTable> packed_;
  Vec safe_input_, input_lower_, input_upper_;
};

/// Empty if every magnitude limit is positive (+inf allowed: no limit; zero, negative or NaN
/// would reject every tick); otherwise "limits.<field>: ..." naming the first bad one.
std::string check_parameter_limits(const ParameterLimits& limits);

/// Empty if `model` names a model the runtime knows ("outer_loop", "inner_loop",
/// "full_state"), otherwise "model: '<name>', expected ...". Database::create and the loader
/// refuse any other name: the hover input (the safe command) depends on it.
std::string check_model_name(const std::string& model);

/// The hover input of a known model by name ("outer_loop" and "inner_loop": zero;
/// "full_state": [m g, 0, 0, 0]). Allocates.
Vec hover_input_for(const std::string& model, const VehicleParams& vehicle, int nu);

}  // namespace epc
