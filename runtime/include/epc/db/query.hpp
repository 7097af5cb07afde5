#pragma once
// The per-tick query of report Alg. 4 (Markov-ordered) and Alg. 1 (importance scan):
// for every independent block, check stored controllers until one satisfies the KKT
// conditions at the current parameters, apply it; a block that finds none solves its
// own soft-constrained fallback QP (eq. 2.36-2.37). The command is always finite.
//
// QueryWorkspace is the per-thread scratch and state (previous controller of each
// block, fallback warm starts). It is sized from a Database at construction; query()
// never allocates, never throws and asserts that the workspace matches the database.
//
// For every input, finite or not, the command is finite and inside the artifact's nominal
// input box (input_lower/upper), and only a kDatabase status says it is the exact MPC's; run-time
// input bounds looser than the nominal ones are replaced by them (QueryResult::clamped_bounds).
#include <cstdint>
#include <vector>

#include "epc/db/database.hpp"
#include "epc/qp/soft_qp.hpp"

namespace epc {

enum class QueryStatus : int {
  kDatabase = 0,  ///< every block answered from the database: the exact MPC command
  kFallback = 1,  ///< at least one block used the fallback QP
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
  kImportanceScan = 1,  ///< all controllers by decreasing importance (Alg. 1)
};

enum class LawForm : int {
  kCompact = 0,   ///< lambda = M_a s_a from the shared per-query U_unc and s
  kEForm = 1,     ///< the report's cached E matrices (needs DatabaseOptions::eform_cache)
  kUncached = 2,  ///< E matrices formed at every check (the report's baseline)
};

struct QueryOptions {
  QueryOrder order = QueryOrder::kMarkov;
  LawForm form = LawForm::kCompact;
  /// Most candidate checks per tick over all blocks; 0 = no cap.
  int max_candidates = 0;
  KktTolerances tolerances;
  /// Also evaluate the full plan U (N nu) into QueryWorkspace::plan() on a database hit.
  bool want_plan = false;
};

struct QueryResult {
  QueryStatus status = QueryStatus::kRejectedInput;
  int candidates_checked = 0;  ///< over all blocks
  int blocks_hit = 0;
  int blocks = 0;
  int fallback_iterations = 0;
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
  /// Oriented controller each block used on the last tick, -1 for a fallback.
  const std::vector<int>& controllers() const { return used_; }
  /// Full plan (N nu) of the last database hit with want_plan; unspecified otherwise.
  const Vec& plan() const { return plan_; }

 private:
  bool check_candidate(int b, int o, const QueryOptions& options);
  void apply_hit(int b, int o, const QueryOptions& options, VecRef u0);
  bool solve_fallback_block(int fb, VecRef u0, QueryResult& result);
  void last_resort(int b, VecRef u0);

  const Database* db_;
  std::vector<LawWorkspace> law_ws_;       // per block
  std::vector<LawWorkspace> fallback_ws_;  // per fallback block
  std::vector<SoftConstrainedQp> fallback_qp_;
  std::vector<std::vector<int>> fallback_warm_;
  std::vector<int> fallback_warm_size_;
  std::vector<char> fallback_done_;
  Vec fallback_h_;
  Vec theta_, g_, theta_f_, g_f_, plan_, u_block_;
  std::vector<int> previous_;  // Markov state: last controller that applied, per block
  std::vector<int> used_;      // controller of the last tick, -1 for a fallback
  std::vector<int> mirrored_rows_;
  std::vector<std::vector<std::uint32_t>> stamp_;  // per table: generation a candidate was checked
  std::uint32_t generation_ = 0;
  bool has_last_ = false;
  Vec last_u0_;
  Vec gu_nominal_;  // mu: the artifact's stacked input bounds, the loosest a tick may use
  double limit_scale_[5] = {0, 0, 0, 0, 0};  // DBL_MAX / magnitude limit per field
};

}  // namespace epc
