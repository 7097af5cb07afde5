#pragma once
// The per-tick query of report Alg. 4 (Markov-ordered) and Alg. 1 (importance scans):
// for every independent block, check stored controllers until one satisfies the KKT
// conditions at the current parameters, apply it; a block that finds none solves its
// own soft-constrained fallback QP (eq. 2.36-2.37). The command is always finite.
//
// QueryWorkspace is the per-thread scratch and state (previous controller of each
// block, fallback warm starts). It is sized from a Database at construction; query()
// never allocates, never throws and asserts that the workspace matches the database.
//
// A tick is bounded: the Markov order checks at most a budget of candidates per block (derived
// from the database's transition statistics, Database::candidate_budget); a block that finds
// none solves its exact QP warm-started from what the checks learned, answers from the stored
// controller of the optimal active set where there is one, the solver's optimum where there is
// not, and the soft-constrained fallback where the exact QP is infeasible (docs/runtime.md).
//
// For every input, finite or not, the command is finite and inside the artifact's nominal
// input box (input_lower/upper); kDatabase says it is a stored controller's exact MPC command,
// kFallback that at least one block came from a solve (QueryResult::blocks_solved says how many
// of them are still the exact MPC's); run-time input bounds looser than the nominal ones are
// replaced by them (QueryResult::clamped_bounds).
#include <cstdint>
#include <vector>

#include "epc/db/database.hpp"
#include "epc/qp/soft_qp.hpp"

namespace epc {

enum class QueryStatus : int {
  /// Every block answered by a stored controller (found by the checks, or beyond the budget by
  /// the solve): the exact MPC command.
  kDatabase = 0,
  /// At least one block was answered by a solve: its exact QP's optimum (blocks_solved), or
  /// where that QP is infeasible the soft-constrained fallback's (blocks_soft).
  kFallback = 1,
  /// At least one block used the clipped unconstrained law (its fallback failed), or an answer
  /// left the nominal input box by more than the primal tolerance and was clipped into it.
  kLastResort = 2,
  /// Parameters of the wrong size, non-finite, or beyond the artifact's magnitude limits
  /// (DatabaseData::limits); the previous command (or the safe input) was returned.
  kRejectedInput = 3,
};
const char* to_string(QueryStatus s);

enum class QueryOrder : int {
  kMarkov = 0,  ///< successors of the previous controller, then the cold-start order (Alg. 4)
  /// All controllers by decreasing stored importance (the artifact's `importance`, the visit
  /// counts of the build): a static frequency-ordered scan.
  kImportanceScan = 1,
  /// All controllers by last use, most recent first: Alg. 1 as the report flies it (line 10:
  /// importance <- current time on every hit, the table kept sorted by it). The order is the
  /// workspace's (QueryWorkspace::recency_first), starts as the stored importance order and
  /// follows every hit in O(1) (move to front).
  kLastUse = 2,
};

enum class LawForm : int {
  kCompact = 0,   ///< lambda = M_a s_a from the shared per-query U_unc and s
  kEForm = 1,     ///< the report's cached E matrices (needs DatabaseOptions::eform_cache)
  kUncached = 2,  ///< E matrices formed at every check (the report's baseline)
};

/// What a block does when no candidate within the budget applies.
enum class MissPolicy : int {
  /// The block's exact QP (horizon N, hard rows), warm-started (WarmStart) and iteration-bounded;
  /// its optimal active set is looked up among the stored controllers (a stored one answers as a
  /// database hit, byte-identical to a check that reaches it). Where the exact QP is infeasible
  /// or does not finish, the soft-constrained fallback (eq. 2.36-2.37). A block whose table
  /// holds no controller (a database built only for its fallback) takes the soft fallback.
  kSolve = 0,
  /// The soft-constrained fallback only (eq. 2.36-2.37), warm-started from its own last tick.
  kSoftFallback = 1,
};

/// Where the exact solve of a missing block starts (when the block's previous tick was not a
/// solve; after one, the solver continues from its own last active set).
enum class WarmStart : int {
  kNearest = 0,       ///< the checked candidate with the smallest violation (LawCheck::worst)
  kMostProbable = 1,  ///< the first candidate checked: the likeliest successor (Omega order)
  kCold = 2,          ///< an empty set (a cold solve)
};

struct QueryOptions {
  QueryOrder order = QueryOrder::kMarkov;
  LawForm form = LawForm::kCompact;
  /// Most candidate checks per tick over all blocks; 0 = no cap.
  int max_candidates = 0;
  /// Candidate checks per block and tick after a database answer of the block: -1 = the
  /// database's Markov-derived budget (Database::candidate_budget) for the Markov order and none
  /// for the two scans; 0 = no budget; k > 0 = k per block, for any order.
  int candidate_budget = -1;
  /// The same for a block without a previous controller (after a reset; Markov order only):
  /// -1 = Database::cold_budget, 0 = none, k > 0 = k.
  int cold_budget = -1;
  MissPolicy miss = MissPolicy::kSolve;
  WarmStart warm_start = WarmStart::kNearest;
  KktTolerances tolerances;
  /// Also evaluate the full plan U (N nu) into QueryWorkspace::plan() on a database hit.
  bool want_plan = false;
};

struct QueryResult {
  QueryStatus status = QueryStatus::kRejectedInput;
  /// Candidate checks over all blocks (the check that confirms a controller a solve found is
  /// part of the solve and not counted).
  int candidates_checked = 0;
  int blocks_hit = 0;  ///< blocks answered by a stored controller
  int blocks = 0;
  /// Of blocks_hit: found by the exact solve after the budget ran out (MissPolicy::kSolve).
  int blocks_found_by_solve = 0;
  /// Blocks answered by the exact QP's optimum with an active set the database does not hold.
  int blocks_solved = 0;
  /// Blocks answered by the soft-constrained fallback (eq. 2.36-2.37) or its last resort.
  int blocks_soft = 0;
  int solves = 0;                        ///< exact solves run (at most one per block)
  int solve_iterations = 0;              ///< add/drop steps of the exact solves
  int fallback_iterations = 0;           ///< add/drop steps of the soft fallback
  const char* rejected_field = nullptr;  ///< for kRejectedInput: which parameter was bad
  /// Input bounds (entries of gu) looser than the artifact's nominal ones: the query used the
  /// nominal bound for each of them (run-time bounds may only tighten, docs/runtime.md).
  int clamped_bounds = 0;
};

class QueryWorkspace {
 public:
  /// Sizes everything for `db` (which must outlive the workspace). Allocates.
  explicit QueryWorkspace(const Database& db);

  /// One tick. p: the parameters (MpcParameters::nominal sizes). u0 (nu) receives the
  /// command. Updates the previous-controller state. Does not allocate.
  QueryResult query(const MpcParameters& p, const QueryOptions& options, VecRef u0);

  /// Forget the previous controllers and warm starts (e.g. after a mode switch).
  void reset();

  const Database& database() const { return *db_; }
  /// Oriented controller each block used on the last tick, -1 for a solve or fallback.
  const std::vector<int>& controllers() const { return used_; }
  /// Full plan (N nu) of the last database hit with want_plan; unspecified otherwise.
  const Vec& plan() const { return plan_; }

  // Importance of Alg. 1 (line 10): the time of a controller's last use. Every block answered
  // by a stored controller (found by the checks or by the solve), under any order, sets that
  // controller's importance to the current tick and moves it to the front of its table's list;
  // blocks sharing a table share the list (in block order within a tick). The list starts as
  // Database::importance_order and survives reset(); reset_importance() restores it. None of
  // these allocates.
  /// The most recently used oriented controller of table t, -1 for an empty table.
  int recency_first(int t) const { return recency_[static_cast<std::size_t>(t)].head; }
  /// The controller used after o (less recently), -1 after the last.
  int recency_next(int t, int o) const {
    return recency_[static_cast<std::size_t>(t)].next[static_cast<std::size_t>(o)];
  }
  /// The least important controller of table t (the one Alg. 1 lines 19-20 evict), -1 if empty.
  int least_recent(int t) const { return recency_[static_cast<std::size_t>(t)].tail; }
  /// Importance of oriented controller o of table t: the tick (1, 2, ...: queries that were
  /// not rejected) of its last use, 0 if it was not used since construction.
  std::uint64_t last_use(int t, int o) const {
    return recency_[static_cast<std::size_t>(t)].last_use[static_cast<std::size_t>(o)];
  }
  /// Queries answered so far (the clock of last_use).
  std::uint64_t ticks() const { return tick_; }
  /// Restores every table's list to Database::importance_order and forgets the last uses.
  void reset_importance();

 private:
  LawCheck check_candidate(int b, int o, const QueryOptions& options);
  void apply_hit(int b, int o, const QueryOptions& options, VecRef u0);
  /// The exact solve of block b; the stored controller it finds (checked, -1 if none applies),
  /// or -2 when the solve gave no optimum. Writes the solver's command otherwise.
  int solve_block(int b, int warm_o, const QueryOptions& options, VecRef u0, QueryResult& result);
  bool solve_fallback_block(int fb, VecRef u0, QueryResult& result);
  void last_resort(int b, VecRef u0);
  /// Writes the rows of oriented controller o of block b's table into `out`; returns the count.
  int oriented_rows(int b, int o, int* out) const;
  /// Sets the importance of oriented controller o of table t to the current tick and moves it
  /// to the front of the table's list (Alg. 1 line 10). O(1).
  void touch(int t, int o);

  // Per table: an intrusive doubly linked list over the oriented controllers, most recent
  // first, so that keeping the table sorted by last use costs O(1) per hit instead of a sort.
  struct RecencyList {
    std::vector<int> next, prev;
    std::vector<std::uint64_t> last_use;
    int head = -1, tail = -1;
  };

  const Database* db_;
  std::vector<LawWorkspace> law_ws_;       // per block
  std::vector<LawWorkspace> fallback_ws_;  // per fallback block
  std::vector<SoftConstrainedQp> fallback_qp_;
  std::vector<std::vector<int>> fallback_warm_;
  std::vector<int> fallback_warm_size_;
  std::vector<char> fallback_done_;
  // The exact solve per block (a SoftConstrainedQp without soft rows: the hard QP, verified),
  // whether the block's last tick was a solve (then it continues from its own active set),
  // and scratch for h and the warm rows.
  std::vector<SoftConstrainedQp> exact_qp_;
  std::vector<char> solved_last_;
  Vec exact_h_;
  std::vector<int> warm_rows_;
  Vec fallback_h_;
  Vec theta_, g_, theta_f_, g_f_, plan_, u_block_;
  std::vector<int> previous_;  // Markov state: last controller that applied, per block
  std::vector<int> used_;      // controller of the last tick, -1 for a fallback
  std::vector<std::vector<std::uint32_t>> stamp_;  // per table: generation a candidate was checked
  std::uint32_t generation_ = 0;
  std::vector<RecencyList> recency_;  // per table
  std::uint64_t tick_ = 0;
  bool has_last_ = false;
  Vec last_u0_;
  Vec gu_nominal_;  // mu: the artifact's stacked input bounds, the loosest a tick may use
  double limit_scale_[5] = {0, 0, 0, 0, 0};  // DBL_MAX / magnitude limit per field
};

}  // namespace epc
