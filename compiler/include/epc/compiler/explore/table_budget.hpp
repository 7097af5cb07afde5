#pragma once
// The size of a database: a bound on the entries per table and a budget in bytes of the
// artifact, met by removing the least visited entries (DatabaseBuilder::evict_to, the one
// pruning rule), and the curve of coverage against size that lets a user choose the budget.
#include <cstdint>
#include <vector>

#include "epc/compiler/explore/evaluate.hpp"
#include "epc/db/database_data.hpp"

namespace epc::compiler {

struct TableBudget {
  int max_per_table = 0;        ///< entries per table; 0 = no bound
  std::uint64_t max_bytes = 0;  ///< the database alone as an artifact; 0 = no bound
  /// Per table: the first keep_first[t] entries are never removed and do not count against
  /// max_per_table (a database being grown); max_bytes counts them.
  std::vector<std::int64_t> keep_first;
};

struct BudgetedDatabase {
  DatabaseData data;        ///< pruned; Omega and the cold order of what remains
  long pruned = 0;          ///< entries removed
  std::uint64_t bytes = 0;  ///< artifact size of `data` alone
  int per_table = 0;        ///< the entries-per-table bound applied; 0 = none was needed
  /// False when max_bytes cannot be met (the kept entries alone exceed it): `data` is then
  /// the smallest database the budget allows.
  bool fits = true;
};

/// `explored` (the builder's content, unpruned) pruned to the budget: the largest bound on
/// entries per table (at most max_per_table) whose artifact fits max_bytes, found by
/// bisection over the bound. Throws std::runtime_error when the database does not encode.
/// Allocates.
BudgetedDatabase apply_budget(const DatabaseData& explored, const TableBudget& budget);

/// One point of the coverage-versus-size curve.
struct SizePoint {
  int per_table = 0;        ///< entries-per-table bound
  long controllers = 0;     ///< entries kept, all tables
  std::uint64_t bytes = 0;  ///< artifact size of the database alone
  long ticks = 0, hits = 0;
  double coverage() const {
    return ticks ? static_cast<double>(hits) / static_cast<double>(ticks) : 0.0;
  }
};

/// Coverage of `db` pruned to smaller bounds on entries per table (the largest table's size,
/// then halves of it, `points` in all, the largest first): each pruned database flies the
/// evaluation set `source` in closed loop under the runtime's query, as evaluate_database()
/// does; with `remote`, the flights fly there (the same flights: the same curve). Throws
/// std::runtime_error when a pruned database does not load or the remote flights do not
/// complete. Allocates.
std::vector<SizePoint> size_curve(const DatabaseData& db, const TrajectorySource& source,
                                  const PlantFactory& plants, const EvaluationOptions& options,
                                  int points = 8, const RemoteReplay& remote = {});

/// Records the budget and what it kept among `data`'s statistics ("budget.*").
void record_budget(const TableBudget& budget, const BudgetedDatabase& kept, DatabaseData& data);
/// Records a size curve ("size_curve.<i>.per_table|controllers|bytes|coverage"), so that a
/// report shows it.
void record_size_curve(const std::vector<SizePoint>& curve, DatabaseData& data);

}  // namespace epc::compiler
