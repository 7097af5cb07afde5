#pragma once
// Grows a controller database from optimal active sets (report Alg. 3): each observed
// tick's active set of the full QP is split into its blocks, each block's set is
// folded onto its table's canonical orientation, added if new (with its witness), and
// the transition from the block's previous controller is counted in Phi. finish()
// computes the Markov ordering Omega and the cold-start order.
#include <map>
#include <utility>
#include <vector>

#include "epc/db/database.hpp"

namespace epc {

class DatabaseBuilder {
 public:
  /// `base` carries the problem, vehicle, model and fallback; its tables are replaced by
  /// empty ones matching the problem's block structure (or kept, if `keep_tables` and they
  /// match: growth of an existing database). Allocates.
  explicit DatabaseBuilder(DatabaseData base, bool keep_tables = false);

  const BlockStructure& blocks() const { return blocks_; }
  const CondensedMpc& mpc() const { return *mpc_; }
  const ParameterLayout& layout() const { return layout_; }

  /// Records one tick: `active` are the optimal active rows of the full condensed QP at p
  /// (e.g. DualActiveSetQp::active_set()). Writes per block the oriented controller used
  /// into `oriented` (size = blocks; -1 where a block's set was linearly dependent and
  /// not stored). Returns the number of new table entries. Allocates.
  int observe(const MpcParameters& p, IndexSpan active, std::vector<int>* oriented = nullptr);
  /// Starts a new trajectory: the next tick has no predecessor in Phi.
  void break_chain();

  /// Oriented controller of block b's active set `local_rows` (block-local), adding it if
  /// new. -1 if the rows are linearly dependent. Allocates.
  int controller_for(int b, const std::vector<int>& local_rows, const MpcParameters& p,
                     bool* added = nullptr);

  long entries() const;
  /// Distinct oriented controllers seen per table (for saturation statistics).
  std::vector<long> entries_per_table() const;

  /// The database content: importance = visits, Omega from Phi, cold order by visits
  /// (ties by id). Allocates.
  DatabaseData finish() const;

 private:
  DatabaseData data_;
  std::unique_ptr<CondensedMpc> mpc_;
  BlockStructure blocks_;
  std::vector<ParametricQp> block_qps_;
  ParameterLayout layout_;
  std::vector<std::map<std::vector<int>, int>> index_;       // per table: canonical rows -> entry
  std::vector<std::map<std::pair<int, int>, int64_t>> phi_;  // per table
  std::vector<int> previous_;                                // per block
  std::vector<int> row_to_local_;                            // global row -> local row
  std::vector<int> row_to_block_;                            // global row -> block (-1 constant)
};

}  // namespace epc
