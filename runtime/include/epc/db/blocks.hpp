#pragma once
// Independent blocks of the condensed QP (architecture notes, "Decomposition"): the
// connected components of the decision variables, two variables being linked when H
// couples them or a constraint row involves both. Blocks with identical local H and
// Gamma (in ascending local order) form one class and share a controller table; a block
// whose rows come in +/- pairs is sign-symmetric.
#include <vector>

#include "epc/mpc/condensed.hpp"

namespace epc {

struct BlockStructure {
  struct Block {
    std::vector<int> vars;  ///< ascending global variable indices
    std::vector<int> rows;  ///< ascending global row indices
    int table = 0;          ///< class (table) index
  };
  struct Table {
    int representative = 0;   ///< first block of the class
    std::vector<int> mirror;  ///< local row -> mirrored local row; empty if not symmetric
  };
  std::vector<Block> blocks;  ///< ordered by their smallest variable
  std::vector<Table> tables;  ///< ordered by their first block
  /// Rows of Gamma with no non-zero coefficient: pure feasibility conditions 0 <= gamma_i.
  std::vector<int> constant_rows;
};

/// Decomposes the condensed problem. Exact zeros define the sparsity; classes need local H
/// and Gamma equal to `tol` relative. Allocates.
BlockStructure decompose(const CondensedMpc& mpc, double tol = 1e-12);

}  // namespace epc
