#pragma once
// Markov-chain analysis of a database's transition counts (report section 3.1): the
// order-1 chain over the oriented controllers of each table, its stationary distribution,
// its closed classes, and the number of candidates the query is expected to check.
//
// The chain. P = Phi with normalized rows (the report's Phi-bar), with the ends of flights
// made explicit: a controller's visits count every tick it was used, its transitions every
// such tick but the last of a flight, so ends_j = max(0, visits_j - sum_i Phi(j, i)) ticks of
// j had no successor. Row j follows Phi with probability out_j / (out_j + ends_j) and
// otherwise restarts from the cold-start distribution q = visits / sum(visits) (uniform when
// nothing was visited). A dead end (no outgoing transition) always restarts: the query then
// finds Omega(j) empty and scans the cold-start order, as at the start of a flight. Without
// the ends, a flight that finished on a controller with only a self-transition would make
// it absorbing and pi a point mass on it. Where visits do not exceed the counted transitions
// (a hand-built table), P is Phi row-normalized with restarts at dead ends only.
//
// The stationary distribution. pi' P = pi', sum(pi) = 1, solved with UMFPACK in renewal
// form: expected visits between restarts, (I - Q') x = q with Q the Phi part of P, a matrix
// as sparse as Phi (no dense restart or normalization row), then scaled to sum 1. When the chain is
// reducible (several closed classes), pi is the long-run distribution of the chain started from q:
// pi = sum_C a_C pi_C, with pi_C the stationary distribution of the closed class C and a_C the
// probability that the chain started from q ends in C (q(C) plus the flow from the transient
// controllers into C). Transient controllers get pi = 0. It is the Cesaro limit of q' P^k, so it
// does not depend on a choice of class and it is the distribution a query started cold settles
// into.
//
// Expected candidates (per block query, as QueryWorkspace::query counts them). For a
// transition j -> i the Markov-ordered query checks, in this order, Omega(j) (the
// previous controller itself only where it is its own successor), then the cold-start
// order, skipping every candidate already checked for this block on this tick; the rank
// of i in that list (1-based) is the number of candidates checked. A restart is the first
// tick of a flight, which the query starts without a previous controller (a fresh or reset
// workspace): its rank is the one in the cold-start order alone. The importance scan
// checks by decreasing importance (ties by id, as Database::importance_order). Both are
// averaged as sum_j pi_j sum_i P(j, i) rank_j(i). Ticks whose block misses (the query
// checks every candidate up to the cap, then falls back) are not part of the expectation;
// neither is the Markov state a miss leaves behind (the query keeps the last controller
// that applied).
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
