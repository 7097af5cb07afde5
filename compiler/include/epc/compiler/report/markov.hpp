#pragma once
// Markov-chain analysis of a database's transition counts (report section 3.1): the
// order-1 chain over the oriented controllers of each table, its stationary distribution,
// its closed classes, and the number of candidates the query is expected to check.
//
// The chain. P = Phi with normalized rows (the report's Phi-bar), except that a row with
// no outgoing transition (a dead end: the last controller of a flight that was never left
// otherwise) restarts from the cold-start distribution q = visits / sum(visits) (uniform
// when no controller was visited). That is what the query does after a dead end: Omega(j)
// is empty, so the cold-start order is scanned, and the next controller is drawn as at the
// start of a flight. With the restart every row of P sums to 1.
//
// The stationary distribution. pi' P = pi', sum(pi) = 1, solved as a sparse linear system
// with UMFPACK. When the chain is reducible (several closed classes), pi is the long-run
// distribution of the chain started from q: pi = sum_C a_C pi_C, with pi_C the stationary
// distribution of the closed class C and a_C the probability that the chain started from q
// ends in C (q(C) plus the flow from the transient controllers into C). Transient
// controllers get pi = 0. It is the Cesaro limit of q' P^k, so it does not depend on a
// choice of class and it is the distribution a query started cold settles into.
//
// Expected candidates (per block query, as QueryWorkspace::query counts them). For a
// transition j -> i the Markov-ordered query checks, in this order, Omega(j) (the
// previous controller itself only where it is its own successor), then the cold-start
// order, skipping every candidate already checked for this block on this tick; the rank
// of i in that list (1-based) is the number of candidates checked. The importance scan
// checks by decreasing importance (ties by id, as Database::importance_order). Both are
// averaged as sum_j pi_j sum_i P(j, i) rank_j(i). Ticks whose block misses (the query
// checks every candidate up to the cap, then falls back) and the first tick of a flight
// (no previous controller) are not part of the expectation.
#include <vector>

#include "epc/db/database_data.hpp"

namespace epc::compiler {

struct TableChainAnalysis {
  int table = 0;
  int controllers = 0;  ///< oriented controllers of the table (n)
  /// (n) pi over the oriented controllers; sums to 1, 0 on transient controllers.
  std::vector<double> stationary;
  /// Expected candidates checked per block query under the stored ordering (Omega, then the
  /// cold-start order), weighted by pi. >= 1 (0 for an empty table).
  double expected_candidates_markov = 0;
  /// The same under the importance scan, which ignores the previous controller.
  double expected_candidates_scan = 0;
  /// Closed communicating classes of P (strongly connected components that no transition
  /// leaves, restarts included), each sorted, ordered by their smallest controller.
  std::vector<std::vector<int>> recurrent_classes;
  /// Controllers in no closed class, ascending: the chain leaves them and never comes back.
  std::vector<int> transient;
  /// Controllers with no transition in Phi from another controller, ascending: reached only
  /// as a chain start (a self-transition needs the controller to be in use already).
  /// Pruning candidates.
  std::vector<int> never_entered;
  /// ||pi' P - pi'||_1; +infinity when the sparse solve failed (pi is then empty).
  double residual = 0;
};

struct ChainAnalysis {
  std::vector<TableChainAnalysis> tables;  ///< one per table, in the database's order
};

/// Analyses every table of `db`. Phi entries with an id out of range or a count <= 0 are
/// ignored; a cold_order that is not a permutation is read as its first occurrences followed
/// by the missing controllers in id order. Allocates; O(nnz(Phi) + n) besides the sparse LU.
ChainAnalysis analyse_chain(const DatabaseData& db);

}  // namespace epc::compiler
