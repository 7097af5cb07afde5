// Content checks shared by the writer (it refuses to write what the loader would refuse)
// and the loader (the file is untrusted). Messages name the dataset's full HDF5 path.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "encoding.hpp"
#include "epc/control/parametric_qp.hpp"
#include "epc/db/blocks.hpp"
#include "epc/db/database.hpp"
#include "epc/mpc/condensed.hpp"
#include "epc/mpc/limits.hpp"

namespace epc::io::detail {
namespace {

std::string at(Ds id, const std::string& db, std::size_t table = 0) {
  return full_path(id, db, table) + ": ";
}

// MpcProblem::validate() names a field first; point at the dataset that holds it.
Ds problem_dataset(const std::string& message) {
  struct Prefix {
    const char* text;
    Ds id;
  };
  static const Prefix prefixes[] = {
      {"nx", Ds::kDatabase_problem_nx},
      {"horizon", Ds::kDatabase_problem_N},
      {"dt", Ds::kDatabase_problem_dt},
      {"A:", Ds::kDatabase_problem_A},
      {"B:", Ds::kDatabase_problem_B},
      {"Q[", Ds::kDatabase_problem_Q},
      {"R[", Ds::kDatabase_problem_R},
      {"Gx[", Ds::kDatabase_problem_Gx},
      {"Gu[", Ds::kDatabase_problem_Gu},
      {"gx", Ds::kDatabase_problem_gx},
      {"gu[", Ds::kDatabase_problem_gu},
      {"row_side", Ds::kDatabase_problem_row_side},
      {"row_step", Ds::kDatabase_problem_row_step},
      {"row_box_index", Ds::kDatabase_problem_row_box_index},
      {"row_box_sign", Ds::kDatabase_problem_row_box_sign},
  };
  for (const Prefix& p : prefixes)
    if (message.compare(0, std::strlen(p.text), p.text) == 0) return p.id;
  return Ds::kDatabase_problem_A;
}

bool has_nul(const std::string& s) {
  return s.find('\0') != std::string::npos;
}

// Offsets into a flat array: start at 0, non-decreasing, end at `total`.
std::string check_offsets(const std::vector<std::int64_t>& off, std::size_t total,
                          const std::string& where, const char* flat) {
  std::ostringstream os;
  if (off.empty()) {
    os << where << "expected at least one offset (0)";
  } else if (off.front() != 0) {
    os << where << "offset 0 is " << off.front() << ", expected 0";
  } else {
    for (std::size_t i = 1; i < off.size(); ++i)
      if (off[i] < off[i - 1]) {
        os << where << "offset " << i << " is " << off[i] << ", below offset " << i - 1 << " ("
           << off[i - 1] << "); expected non-decreasing offsets";
        return os.str();
      }
    if (off.back() != static_cast<std::int64_t>(total))
      os << where << "last offset is " << off.back() << ", expected the size of " << flat << " ("
         << total << ")";
  }
  return os.str();
}

// Ids in [0, n).
std::string check_ids(const std::vector<std::int32_t>& ids, std::int64_t n,
                      const std::string& where, const char* what) {
  for (std::size_t i = 0; i < ids.size(); ++i)
    if (ids[i] < 0 || ids[i] >= n) {
      std::ostringstream os;
      os << where << "entry " << i << " is " << ids[i] << ", expected " << what << " in [0, " << n
         << ")";
      return os.str();
    }
  return {};
}

std::string check_table(const DatabaseData& db, std::size_t t, std::int64_t theta_size,
                        std::int64_t bound_size) {
  const ControllerTableData& c = db.tables[t];
  const std::string& n = db.name;
  std::ostringstream os;
  if (c.table_rows < 0) {
    os << at(Ds::kTable_table_rows, n, t) << c.table_rows << ", expected >= 0";
    return os.str();
  }
  if (c.table_vars < 1) {
    os << at(Ds::kTable_table_vars, n, t) << c.table_vars << ", expected >= 1";
    return os.str();
  }
  const auto rows = static_cast<std::size_t>(c.table_rows);
  if (!c.mirror.empty()) {
    const std::string w = at(Ds::kTable_mirror, n, t);
    if (c.mirror.size() != rows) {
      os << w << c.mirror.size() << " entries, expected table_rows (" << rows << ") or none";
      return os.str();
    }
    std::string e = check_ids(c.mirror, c.table_rows, w, "a row");
    if (!e.empty()) return e;
    for (std::size_t i = 0; i < rows; ++i) {
      const auto j = static_cast<std::size_t>(c.mirror[i]);
      if (j == i || static_cast<std::size_t>(c.mirror[j]) != i) {
        os << w << "row " << i << " -> " << j << " -> " << c.mirror[j]
           << "; expected an involution without fixed points (mirror[mirror[i]] == i != "
              "mirror[i])";
        return os.str();
      }
    }
  }

  std::string e = check_offsets(c.active_offsets, c.active_rows.size(),
                                at(Ds::kTable_active_offsets, n, t), "active_rows");
  if (!e.empty()) return e;
  const std::int64_t E = c.entries();
  e = check_ids(c.active_rows, c.table_rows, at(Ds::kTable_active_rows, n, t), "a row");
  if (!e.empty()) return e;
  std::vector<char> seen(rows, 0);
  for (std::int64_t k = 0; k < E; ++k) {
    const auto b = static_cast<std::size_t>(c.active_offsets[static_cast<std::size_t>(k)]);
    const auto end = static_cast<std::size_t>(c.active_offsets[static_cast<std::size_t>(k) + 1]);
    if (end - b > static_cast<std::size_t>(c.table_vars)) {
      os << at(Ds::kTable_active_offsets, n, t) << "entry " << k << " has " << end - b
         << " active rows, expected at most table_vars (" << c.table_vars
         << ") linearly independent rows";
      return os.str();
    }
    for (std::size_t i = b; i < end; ++i) {
      char& s = seen[static_cast<std::size_t>(c.active_rows[i])];
      if (s) {
        os << at(Ds::kTable_active_rows, n, t) << "entry " << k << " lists row " << c.active_rows[i]
           << " twice, expected distinct rows";
        return os.str();
      }
      s = 1;
    }
    for (std::size_t i = b; i < end; ++i) seen[static_cast<std::size_t>(c.active_rows[i])] = 0;
  }

  const std::string mo = at(Ds::kTable_matrix_offsets, n, t);
  if (c.matrix_offsets.size() != c.active_offsets.size()) {
    os << mo << c.matrix_offsets.size() << " offsets, expected entries + 1 ("
       << c.active_offsets.size() << ")";
    return os.str();
  }
  if (c.matrix_offsets.front() != 0) {
    os << mo << "offset 0 is " << c.matrix_offsets.front() << ", expected 0";
    return os.str();
  }
  for (std::int64_t k = 0; k < E; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const std::int64_t na = c.active_offsets[i + 1] - c.active_offsets[i];  // <= table_vars
    // matrix_offsets[i] is the checked cumulative sum: no overflow.
    if (c.matrix_offsets[i + 1] != c.matrix_offsets[i] + na * na) {
      os << mo << "offset " << k + 1 << " is " << c.matrix_offsets[i + 1]
         << ", expected the cumulative na^2 " << c.matrix_offsets[i] + na * na << " (entry " << k
         << " has " << na << " active rows)";
      return os.str();
    }
  }
  if (c.matrix_offsets.back() != static_cast<std::int64_t>(c.matrices.size())) {
    os << mo << "last offset is " << c.matrix_offsets.back() << ", expected the size of matrices ("
       << c.matrices.size() << ")";
    return os.str();
  }

  auto sized = [&](Ds id, std::size_t size, std::int64_t expected, const char* what) {
    if (static_cast<std::int64_t>(size) == expected) return std::string();
    std::ostringstream s;
    s << at(id, n, t) << size << " elements, expected " << what << " (" << expected << ")";
    return s.str();
  };
  if (!(e = sized(Ds::kTable_witness_theta, c.witness_theta.size(), E * theta_size,
                  "entries x theta_size"))
           .empty())
    return e;
  if (!(e = sized(Ds::kTable_witness_bounds, c.witness_bounds.size(), E * bound_size,
                  "entries x bound_size"))
           .empty())
    return e;
  if (!(e = sized(Ds::kTable_witness_block, c.witness_block.size(), E, "entries")).empty())
    return e;
  if (!(e = sized(Ds::kTable_witness_mirrored, c.witness_mirrored.size(), E, "entries")).empty())
    return e;
  for (std::size_t i = 0; i < c.witness_mirrored.size(); ++i) {
    const int m = c.witness_mirrored[i];
    if (m != 0 && (m != 1 || !c.symmetric())) {
      os << at(Ds::kTable_witness_mirrored, n, t) << "entry " << i << " is " << m
         << (c.symmetric() ? ", expected 0 or 1"
                           : ", expected 0 (the block is not sign-symmetric)");
      return os.str();
    }
  }

  const std::int64_t O = c.oriented();
  const char* o_text = c.symmetric() ? "oriented controllers, 2 x entries" : "entries";
  if (!(e = sized(Ds::kTable_visits, c.visits.size(), O, o_text)).empty()) return e;
  if (!(e = sized(Ds::kTable_importance, c.importance.size(), O, o_text)).empty()) return e;
  for (std::size_t i = 0; i < c.visits.size(); ++i)
    if (c.visits[i] < 0) {
      os << at(Ds::kTable_visits, n, t) << "entry " << i << " is " << c.visits[i]
         << ", expected >= 0";
      return os.str();
    }

  if (c.phi_to.size() != c.phi_from.size() || c.phi_count.size() != c.phi_from.size()) {
    const Ds bad = c.phi_to.size() != c.phi_from.size() ? Ds::kTable_phi_to : Ds::kTable_phi_count;
    os << at(bad, n, t) << (bad == Ds::kTable_phi_to ? c.phi_to.size() : c.phi_count.size())
       << " elements, expected as many as phi_from (" << c.phi_from.size() << ")";
    return os.str();
  }
  if (!(e = check_ids(c.phi_from, O, at(Ds::kTable_phi_from, n, t), "a controller")).empty())
    return e;
  if (!(e = check_ids(c.phi_to, O, at(Ds::kTable_phi_to, n, t), "a controller")).empty()) return e;
  for (std::size_t i = 0; i < c.phi_from.size(); ++i) {
    if (c.phi_count[i] <= 0) {
      os << at(Ds::kTable_phi_count, n, t) << "entry " << i << " is " << c.phi_count[i]
         << ", expected a count > 0";
      return os.str();
    }
    if (i > 0 && std::make_pair(c.phi_from[i - 1], c.phi_to[i - 1]) >=
                     std::make_pair(c.phi_from[i], c.phi_to[i])) {
      os << at(Ds::kTable_phi_from, n, t) << "transition " << i << " (" << c.phi_from[i] << " -> "
         << c.phi_to[i] << ") does not follow transition " << i - 1 << " (" << c.phi_from[i - 1]
         << " -> " << c.phi_to[i - 1] << "); expected (from, to) strictly increasing";
      return os.str();
    }
  }

  const std::string oo = at(Ds::kTable_omega_offsets, n, t);
  if (static_cast<std::int64_t>(c.omega_offsets.size()) != O + 1) {
    os << oo << c.omega_offsets.size() << " offsets, expected oriented controllers + 1 (" << O + 1
       << ")";
    return os.str();
  }
  if (!(e = check_offsets(c.omega_offsets, c.omega.size(), oo, "omega")).empty()) return e;
  if (!(e = check_ids(c.omega, O, at(Ds::kTable_omega, n, t), "a controller")).empty()) return e;

  for (const auto& [id, v] :
       {std::pair<Ds, std::int32_t>{Ds::kTable_candidate_budget, c.candidate_budget},
        {Ds::kTable_cold_budget, c.cold_budget}})
    if (v < 0) {
      os << at(id, n, t) << v << ", expected a count of checks >= 0 (0: not recorded)";
      return os.str();
    }

  const std::string co = at(Ds::kTable_cold_order, n, t);
  if (!(e = sized(Ds::kTable_cold_order, c.cold_order.size(), O, o_text)).empty()) return e;
  std::vector<char> listed(static_cast<std::size_t>(O), 0);
  for (std::size_t i = 0; i < c.cold_order.size(); ++i) {
    const std::int32_t o = c.cold_order[i];
    if (o < 0 || o >= O || listed[static_cast<std::size_t>(o)]) {
      os << co << "entry " << i << " is " << o << ", expected a permutation of 0.." << O - 1
         << (o >= 0 && o < O ? " (listed twice)" : " (out of range)");
      return os.str();
    }
    listed[static_cast<std::size_t>(o)] = 1;
  }
  return {};
}

// Doubles CondensedMpc and decompose() hold at once, from the problem's dimensions.
std::uint64_t condensed_bytes(const MpcProblem& p) {
  const auto nx = static_cast<std::uint64_t>(p.nx), nu = static_cast<std::uint64_t>(p.nu),
             N = static_cast<std::uint64_t>(p.N);
  const auto m =
      static_cast<std::uint64_t>(p.state_constraint_count() + p.input_constraint_count());
  const std::uint64_t X = N * nx, U = N * nu;
  // H, Rbar, h_u, and two local copies; Gamma (and its local copy); Bbar, h_r; Qbar; Cbar,
  // h_c, gamma_c; Gxbar, Gubar.
  const long double doubles = 5.0L * U * U + 2.0L * m * U + 2.0L * X * U + 1.0L * X * X +
                              2.0L * X * nx + 1.0L * m * nx + 1.0L * m * X + 1.0L * m * U;
  return doubles * 8.0L > 1.8e19L ? UINT64_MAX : static_cast<std::uint64_t>(doubles * 8.0L);
}

}  // namespace

std::string check_problem(const DatabaseData& db) {
  const std::string base = database_path(db.name);
  if (has_nul(db.model)) return base + ": attribute model contains a NUL character";
  if (has_nul(db.vehicle_name)) return base + ": attribute vehicle_name contains a NUL character";
  const MpcProblem& p = db.problem;
  std::string e = p.validate();
  if (!e.empty()) {
    // "dt: ..." under /problem/dt reads "/problem/dt: ...": the field once.
    const Ds id = problem_dataset(e);
    const std::string path = full_path(id, db.name, 0);
    const std::string leaf = path.substr(path.rfind('/') + 1) + ": ";
    if (e.compare(0, leaf.size(), leaf) == 0) e.erase(0, leaf.size());
    return path + ": " + e;
  }

  e = db.vehicle.validate();
  if (!e.empty()) {
    Ds id = Ds::kDatabase_vehicle_inertia;
    if (e.find("mass") != std::string::npos) id = Ds::kDatabase_vehicle_mass;
    if (e.find("gravity") != std::string::npos) id = Ds::kDatabase_vehicle_gravity;
    return at(id, db.name) + e;
  }
  std::ostringstream os;
  const FallbackSpec& f = db.fallback;
  if (f.horizon < 1 || f.horizon > p.N) {
    os << at(Ds::kDatabase_fallback_horizon, db.name) << f.horizon << ", expected 1..N (" << p.N
       << ")";
  } else if (!(f.slack_weight > 0.0) || !(f.slack_weight <= kMaxFallbackSlackWeight)) {
    os << at(Ds::kDatabase_fallback_slack_weight, db.name) << f.slack_weight
       << ", expected a penalty in (0, " << kMaxFallbackSlackWeight << "]";
  } else if (f.max_iterations < 1 || f.max_iterations > kMaxFallbackIterations) {
    os << at(Ds::kDatabase_fallback_max_iterations, db.name) << f.max_iterations << ", expected 1.."
       << kMaxFallbackIterations << " (the fallback's add/drop steps per tick)";
  } else if (const std::string bad = check_parameter_limits(db.limits); !bad.empty()) {
    // Non-finite values are refused for every dataset before this.
    os << at(Ds::kDatabase_parameter_limits, db.name) << bad;
  } else {
    for (std::size_t i = 0; i < db.statistics.size(); ++i) {
      const std::string& k = db.statistics[i].first;
      if (k.empty() || has_nul(k)) {
        os << at(Ds::kDatabase_statistics_names, db.name) << "entry " << i
           << (k.empty() ? " is empty" : " contains a NUL character")
           << ", expected a non-empty name";
        break;
      }
    }
  }
  return os.str();
}

std::string check_tables(const DatabaseData& db, std::uint64_t max_condensed_bytes) {
  const MpcProblem& p = db.problem;
  ParameterLayout layout;
  layout.nx = p.nx;
  layout.nu = p.nu;
  layout.N = p.N;
  layout.mx = p.state_constraint_count();
  layout.mu = p.input_constraint_count();
  for (std::size_t t = 0; t < db.tables.size(); ++t) {
    std::string e = check_table(db, t, layout.theta_size(), layout.bound_size());
    if (!e.empty()) return e;
  }

  const std::uint64_t need = condensed_bytes(p);
  if (need > max_condensed_bytes) {
    std::ostringstream os;
    os << database_path(db.name) << "/problem: the condensed problem (N = " << p.N
       << ", nx = " << p.nx << ", nu = " << p.nu << ", " << layout.bound_size()
       << " rows) needs about " << need << " bytes to check the tables, above the limit of "
       << max_condensed_bytes;
    return os.str();
  }
  const CondensedMpc mpc(p);
  const BlockStructure bs = decompose(mpc);
  std::ostringstream os;
  if (bs.tables.size() != db.tables.size()) {
    os << database_path(db.name) << "/tables: " << db.tables.size()
       << " tables, expected one per block class of the problem (" << bs.tables.size() << ")";
    return os.str();
  }
  for (std::size_t t = 0; t < db.tables.size(); ++t) {
    const ControllerTableData& c = db.tables[t];
    const BlockStructure::Table& bt = bs.tables[t];
    const BlockStructure::Block& rep = bs.blocks[static_cast<std::size_t>(bt.representative)];
    if (static_cast<std::size_t>(c.table_rows) != rep.rows.size()) {
      os << at(Ds::kTable_table_rows, db.name, t) << c.table_rows
         << ", expected the rows of block class " << t << " (" << rep.rows.size() << ")";
      return os.str();
    }
    if (static_cast<std::size_t>(c.table_vars) != rep.vars.size()) {
      os << at(Ds::kTable_table_vars, db.name, t) << c.table_vars
         << ", expected the variables of block class " << t << " (" << rep.vars.size() << ")";
      return os.str();
    }
    if (c.mirror.size() != bt.mirror.size() ||
        !std::equal(c.mirror.begin(), c.mirror.end(), bt.mirror.begin())) {
      os << at(Ds::kTable_mirror, db.name, t);
      if (bt.mirror.empty())
        os << "expected none: block class " << t << " is not sign-symmetric";
      else if (c.mirror.empty())
        os << "missing: block class " << t << " is sign-symmetric";
      else
        os << "differs from the mirror map of block class " << t;
      return os.str();
    }
    for (std::size_t i = 0; i < c.witness_block.size(); ++i) {
      const std::int32_t b = c.witness_block[i];
      if (b < 0 || static_cast<std::size_t>(b) >= bs.blocks.size() ||
          bs.blocks[static_cast<std::size_t>(b)].table != static_cast<int>(t)) {
        os << at(Ds::kTable_witness_block, db.name, t) << "entry " << i << " is " << b
           << ", expected a block of class " << t << " (one of " << bs.blocks.size() << " blocks)";
        return os.str();
      }
    }
  }
  // What Database::create checks beyond the above (every cached M_a symmetric positive
  // definite), so that a file that loads also builds. Its messages read
  // "tables[T].FIELD: ..." with FIELD the table's dataset.
  const std::string e = validate_tables(db, bs, layout);
  if (e.rfind("tables[", 0) == 0) {
    const std::size_t close = e.find("].");
    const std::size_t colon = e.find(": ", close);
    if (close != std::string::npos && colon != std::string::npos)
      return database_path(db.name) + "/tables/" + e.substr(7, close - 7) + "/" +
             e.substr(close + 2, colon - close - 2) + e.substr(colon);
  }
  if (!e.empty()) return database_path(db.name) + ": " + e;
  return {};
}

}  // namespace epc::io::detail
