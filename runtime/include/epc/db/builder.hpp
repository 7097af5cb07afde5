#pragma once
// Grows a controller database from optimal active sets (report Alg. 3): each observed
// tick's active set of the full QP is split into its blocks, each block's set is
// folded onto its table's canonical orientation, added if new (with its witness), and
// the transition from the block's previous controller is counted in Phi. finish()
// computes the Markov ordering Omega and the cold-start order.
#include <cstddef>
#include <map>
#include <utility>
#include <vector>

#include "epc/db/database.hpp"

namespace epc {

class DatabaseBuilder {
 public:
  /// `base` carries the problem, vehicle, model and fallback; its tables are replaced by
  /// empty ones matching the problem's block structure (or kept, if `keep_tables` and they
  /// match: growth of an existing database). DatabaseBuilder(b.finish(), true) continues
  /// exactly where b stood after a break_chain() (entries, ids, visits, Phi), which is what
  /// build checkpoints rely on; only the admission mark of evict_to() restarts. Allocates.
  explicit DatabaseBuilder(DatabaseData base, bool keep_tables = false);

  const BlockStructure& blocks() const { return blocks_; }
  const CondensedMpc& mpc() const { return *mpc_; }
  const ParameterLayout& layout() const { return layout_; }
  /// The content so far; Phi, Omega, importance and the cold order are only current in
  /// finish()'s result.
  const DatabaseData& data() const { return data_; }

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

  /// The database content: importance = visits (or, with use_last_use_importance, the last-use
  /// times), Omega from Phi, cold order by visits (ties by id). Allocates.
  DatabaseData finish() const;

  /// Switches importance to report Alg. 1's (line 10: the time of the last use; lines 19-20:
  /// evict the least important). From then on finish() reports the times set_last_use()
  /// recorded and evict_to() removes the entries used longest ago (an entry's time is the later
  /// of its two orientations'; ties the lowest id first) with no admission exemption: a new
  /// entry carries the time of the miss that created it (line 22), the most recent there is.
  /// Entries already stored get an importance below any time of use (>= 1) that keeps their
  /// visit order: visits / (1 + most visits of the table). Does not change Phi or the visits.
  /// Allocates nothing.
  void use_last_use_importance();
  bool last_use_importance() const { return last_use_; }
  /// With use_last_use_importance: oriented controller o of table t was used at `time` (>= 1;
  /// an earlier time than the one recorded changes nothing). Returns false, and records
  /// nothing, when t or o is out of range or time is not finite. Does not allocate.
  bool set_last_use(int t, int o, double time);

  /// Counts `count` (> 0) visits of oriented controller o of table t: ticks whose controller
  /// was found by a database query rather than passed through observe(). Returns false, and
  /// counts nothing, when t or o is out of range or count <= 0. Does not allocate.
  bool add_visits(int t, int o, int64_t count = 1);
  /// Counts `count` (> 0) transitions from -> to (oriented controllers of table t) in Phi
  /// (Alg. 3 line 12). Returns false, and counts nothing, when an id is out of range or
  /// count <= 0. Allocates (a new Phi entry).
  bool add_transition(int t, int from, int to, int64_t count = 1);

  /// Bounds every table to at most `max_entries_per_table` entries (stored active sets; an
  /// entry of a symmetric table is two oriented controllers) by removing the least important:
  /// fewest visits (summed over both orientations), ties the oldest (lowest id) first; with
  /// use_last_use_importance, the least recently used (above) instead, and no exemption.
  /// One entry is exempt: the most visited of those added since the previous evict_to() (or
  /// construction; ties the newest) is removed last, so that a full table still admits new
  /// experience (Alg. 1 lines 19-22: the least important element makes room for the new one)
  /// instead of dropping each new controller before it could collect visits. Only one is
  /// exempt, so that a burst of new sets cannot push out controllers in heavy use.
  /// The surviving entries keep their relative order and are renumbered 0..K-1; visits,
  /// importance, witnesses, Phi (transitions that touch a removed controller are dropped)
  /// and the per-block previous controllers follow the new ids.
  /// Returns the number of entries removed. Allocates.
  /// With `admit_newest` false no entry is exempt: a plain least-importance pruning (the final
  /// size bound of an offline build, whose result must not depend on when it was resumed).
  /// With `keep_first` (one count per table), the first keep_first[t] entries of table t are
  /// never removed and do not count against the bound (the entries of a database being
  /// grown, so that the grown one answers everything it did): at most
  /// max_entries_per_table others stay beside them.
  std::size_t evict_to(std::size_t max_entries_per_table, bool admit_newest = true,
                       const std::vector<int64_t>* keep_first = nullptr);

  /// Merges the finished content of another database of the same problem (its tables, as
  /// finish() returns them): entries are deduplicated by canonical active set, the other's
  /// new entries are appended in its order (with their witnesses and M_a), visits and Phi
  /// are summed. This is the deterministic reduction of a parallel or sharded build:
  /// absorbing per-trajectory results in trajectory order gives the same content as
  /// observing those trajectories in sequence. `oriented_map` (optional) receives per table
  /// the global oriented id of each of the other's oriented controllers; `added` per table
  /// the other's entries that were new here. Returns an empty string, or a message (and
  /// changes nothing) when `other` has another table structure or inconsistent arrays.
  /// Allocates.
  std::string absorb(const DatabaseData& other,
                     std::vector<std::vector<int>>* oriented_map = nullptr,
                     std::vector<std::vector<char>>* added = nullptr);
  /// The renumbering of the last evict_to(): per table, for every oriented controller id before
  /// it, the id after it or -1 where the controller was removed (the identity for a table that
  /// was within its bound). Empty before the first evict_to().
  const std::vector<std::vector<int>>& last_eviction_map() const { return eviction_map_; }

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
  bool last_use_ = false;            // importance = last-use time (Alg. 1), not visits
  std::vector<int64_t> evict_mark_;  // per table: entries below it predate the last evict_to()
  std::vector<std::vector<int>> eviction_map_;  // per table: old oriented id -> new, or -1
};

}  // namespace epc
