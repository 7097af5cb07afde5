#pragma once
// The rules a controller table must satisfy, in one place: Database::create, the builder, the
// exploration's merge and the artifact loader (epc::io, which prefixes its dataset paths) all
// call these. Every message reads "tables[T].FIELD: what was found, what was expected", FIELD
// being the table's dataset name in the artifact schema (schema/artifact_v1.json), so a
// loader can point at "/databases/NAME/tables/T/FIELD" without a table of its own.
#include <cstddef>
#include <string>

#include "epc/control/parametric_qp.hpp"
#include "epc/db/blocks.hpp"
#include "epc/db/database_data.hpp"

namespace epc {

/// The rules of table `t` that need only its own arrays and the parameter layout: sizes,
/// offsets (from 0, non-decreasing, ending at their flat array), ids in range, the mirror an
/// involution without fixed points, active rows distinct and at most table_vars, na^2 per
/// cached M_a, Phi sorted by (from, to) with positive counts, the cold order a permutation.
/// Cheap (linear in the table) and safe on any content: nothing is indexed before its range
/// is checked. Empty if the table passes. Allocates.
std::string check_table_structure(const ControllerTableData& table, std::size_t t,
                                  const ParameterLayout& layout);

/// Every rule: the tables' count, rows, variables and mirror against the block classes of
/// the problem (`blocks`), check_table_structure, each witness naming a block of its class,
/// finite values, and every cached M_a symmetric positive definite. Empty if the tables
/// pass. Allocates.
std::string validate_tables(const DatabaseData& data, const BlockStructure& blocks,
                            const ParameterLayout& layout);

}  // namespace epc
