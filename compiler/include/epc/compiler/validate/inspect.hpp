#pragma once
// What `epc inspect` shows of a database: dimensions, controllers and bytes per table, the
// active-set size histogram, the most frequent transitions and the build statistics.
// Offline; allocates.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "epc/db/database_data.hpp"

namespace epc::compiler {

struct TableInspection {
  int table_rows = 0, table_vars = 0;
  bool symmetric = false;
  int blocks = 0;  ///< block instances sharing the table
  long entries = 0, oriented = 0;
  /// Bytes of the per-controller arrays: M_a (na^2 doubles), active rows (int32) and the
  /// witness (theta and bounds doubles, block int32, orientation int8).
  std::uint64_t matrix_bytes = 0, row_bytes = 0, witness_bytes = 0;
  /// histogram[k] = entries with k active rows (k = 0..table_vars).
  std::vector<long> active_set_sizes;
};

struct Transition {
  int table = 0, from = 0, to = 0;
  std::int64_t count = 0;
};

struct DatabaseInspection {
  std::string name, model, vehicle, hash;
  int nx = 0, nu = 0, N = 0;
  int rows = 0;  ///< constraint rows of the condensed QP (m)
  int blocks = 0;
  std::vector<TableInspection> tables;
  std::vector<Transition> top_transitions;  ///< by decreasing count, ties by (table, from, to)
  std::vector<std::pair<std::string, double>> statistics;
  std::string error;  ///< non-empty when the database could not be decomposed
};

/// The inspection of one database; `top` transitions at most.
DatabaseInspection inspect_database(const DatabaseData& data, int top = 10);

}  // namespace epc::compiler
