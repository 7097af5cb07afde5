// inspect_database: sizes and counts read off the flat arrays; the block structure comes
// from decomposing the stored problem, as the runtime does at load.
#include "epc/compiler/validate/inspect.hpp"

#include <algorithm>
#include <exception>
#include <memory>

#include "epc/db/database.hpp"
#include "epc/db/problem_hash.hpp"

namespace epc::compiler {

DatabaseInspection inspect_database(const DatabaseData& data, int top) {
  DatabaseInspection r;
  r.name = data.name;
  r.model = data.model;
  r.vehicle = data.vehicle_name;
  r.hash = hash_hex(problem_hash(data));
  r.nx = data.problem.nx;
  r.nu = data.problem.nu;
  r.N = data.problem.N;
  r.rows = data.problem.state_constraint_count() + data.problem.input_constraint_count();
  r.statistics = data.statistics;

  std::vector<int> blocks_per_table(data.tables.size(), 0);
  std::string error;
  if (const auto db = Database::create(data, &error)) {
    r.blocks = static_cast<int>(db->blocks().blocks.size());
    for (const auto& b : db->blocks().blocks)
      if (b.table >= 0 && static_cast<std::size_t>(b.table) < blocks_per_table.size())
        ++blocks_per_table[static_cast<std::size_t>(b.table)];
  } else {
    r.error = error;
  }

  const auto theta = static_cast<std::uint64_t>(
      data.problem.N * (data.problem.nx + data.problem.nu) + data.problem.nx);
  const auto bounds = static_cast<std::uint64_t>(r.rows);
  for (std::size_t t = 0; t < data.tables.size(); ++t) {
    const ControllerTableData& tb = data.tables[t];
    TableInspection ti;
    ti.table_rows = tb.table_rows;
    ti.table_vars = tb.table_vars;
    ti.symmetric = tb.symmetric();
    ti.blocks = blocks_per_table[t];
    ti.entries = static_cast<long>(tb.entries());
    ti.oriented = static_cast<long>(tb.oriented());
    ti.matrix_bytes = tb.matrices.size() * sizeof(double);
    ti.row_bytes = tb.active_rows.size() * sizeof(std::int32_t);
    ti.witness_bytes = static_cast<std::uint64_t>(ti.entries) *
                       ((theta + bounds) * sizeof(double) + sizeof(std::int32_t) + 1);
    ti.active_set_sizes.assign(static_cast<std::size_t>(std::max(tb.table_vars, 0)) + 1, 0);
    for (long e = 0; e < ti.entries; ++e) {
      const auto na = static_cast<std::size_t>(tb.active_offsets[static_cast<std::size_t>(e) + 1] -
                                               tb.active_offsets[static_cast<std::size_t>(e)]);
      if (na >= ti.active_set_sizes.size()) ti.active_set_sizes.resize(na + 1, 0);
      ++ti.active_set_sizes[na];
    }
    r.tables.push_back(ti);
    for (std::size_t i = 0; i < tb.phi_count.size(); ++i)
      r.top_transitions.push_back(
          {static_cast<int>(t), tb.phi_from[i], tb.phi_to[i], tb.phi_count[i]});
  }
  std::sort(r.top_transitions.begin(), r.top_transitions.end(),
            [](const Transition& a, const Transition& b) {
              if (a.count != b.count) return a.count > b.count;
              if (a.table != b.table) return a.table < b.table;
              return a.from != b.from ? a.from < b.from : a.to < b.to;
            });
  if (static_cast<int>(r.top_transitions.size()) > top)
    r.top_transitions.resize(static_cast<std::size_t>(std::max(top, 0)));
  return r;
}

}  // namespace epc::compiler
