// The table rules of epc/db/table_checks.hpp. The order matters for untrusted content: each
// array is range-checked before anything is indexed through it.
#include "epc/db/table_checks.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <utility>
#include <vector>

namespace epc {
namespace {

// "tables[T].FIELD: " (FIELD: the schema's dataset name).
std::string at(std::size_t t, const char* field) {
  std::ostringstream os;
  os << "tables[" << t << "]." << field << ": ";
  return os.str();
}

bool all_finite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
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

std::string sized(std::size_t t, const char* field, std::size_t size, std::int64_t expected,
                  const char* what) {
  if (static_cast<std::int64_t>(size) == expected) return {};
  std::ostringstream s;
  s << at(t, field) << size << " elements, expected " << what << " (" << expected << ")";
  return s.str();
}

}  // namespace

std::string check_table_structure(const ControllerTableData& c, std::size_t t,
                                  const ParameterLayout& layout) {
  std::ostringstream os;
  if (c.table_rows < 0) {
    os << at(t, "table_rows") << c.table_rows << ", expected >= 0";
    return os.str();
  }
  if (c.table_vars < 1) {
    os << at(t, "table_vars") << c.table_vars << ", expected >= 1";
    return os.str();
  }
  const auto rows = static_cast<std::size_t>(c.table_rows);
  if (!c.mirror.empty()) {
    const std::string w = at(t, "mirror");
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
  std::string e =
      check_offsets(c.active_offsets, c.active_rows.size(), at(t, "active_offsets"), "active_rows");
  if (!e.empty()) return e;
  const std::int64_t E = c.entries();
  e = check_ids(c.active_rows, c.table_rows, at(t, "active_rows"), "a row");
  if (!e.empty()) return e;
  std::vector<char> seen(rows, 0);
  for (std::int64_t k = 0; k < E; ++k) {
    const auto b = static_cast<std::size_t>(c.active_offsets[static_cast<std::size_t>(k)]);
    const auto end = static_cast<std::size_t>(c.active_offsets[static_cast<std::size_t>(k) + 1]);
    if (end - b > static_cast<std::size_t>(c.table_vars)) {
      os << at(t, "active_offsets") << "entry " << k << " has " << end - b
         << " active rows, expected at most table_vars (" << c.table_vars
         << ") linearly independent rows";
      return os.str();
    }
    for (std::size_t i = b; i < end; ++i) {
      char& s = seen[static_cast<std::size_t>(c.active_rows[i])];
      if (s) {
        os << at(t, "active_rows") << "entry " << k << " lists row " << c.active_rows[i]
           << " twice, expected distinct rows";
        return os.str();
      }
      s = 1;
    }
    for (std::size_t i = b; i < end; ++i) seen[static_cast<std::size_t>(c.active_rows[i])] = 0;
  }

  const std::string mo = at(t, "matrix_offsets");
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

  const std::int64_t ts = layout.theta_size(), gs = layout.bound_size();
  if (!(e = sized(t, "witness_theta", c.witness_theta.size(), E * ts, "entries x theta_size"))
           .empty())
    return e;
  if (!(e = sized(t, "witness_bounds", c.witness_bounds.size(), E * gs, "entries x bound_size"))
           .empty())
    return e;
  if (!(e = sized(t, "witness_block", c.witness_block.size(), E, "entries")).empty()) return e;
  if (!(e = sized(t, "witness_mirrored", c.witness_mirrored.size(), E, "entries")).empty())
    return e;
  for (std::size_t i = 0; i < c.witness_mirrored.size(); ++i) {
    const int m = c.witness_mirrored[i];
    if (m != 0 && (m != 1 || !c.symmetric())) {
      os << at(t, "witness_mirrored") << "entry " << i << " is " << m
         << (c.symmetric() ? ", expected 0 or 1"
                           : ", expected 0 (the block is not sign-symmetric)");
      return os.str();
    }
  }

  const std::int64_t O = c.oriented();
  const char* o_text = c.symmetric() ? "oriented controllers, 2 x entries" : "entries";
  if (!(e = sized(t, "visits", c.visits.size(), O, o_text)).empty()) return e;
  if (!(e = sized(t, "importance", c.importance.size(), O, o_text)).empty()) return e;
  for (std::size_t i = 0; i < c.visits.size(); ++i)
    if (c.visits[i] < 0) {
      os << at(t, "visits") << "entry " << i << " is " << c.visits[i] << ", expected >= 0";
      return os.str();
    }

  if (c.phi_to.size() != c.phi_from.size() || c.phi_count.size() != c.phi_from.size()) {
    const bool to = c.phi_to.size() != c.phi_from.size();
    os << at(t, to ? "phi_to" : "phi_count") << (to ? c.phi_to.size() : c.phi_count.size())
       << " elements, expected as many as phi_from (" << c.phi_from.size() << ")";
    return os.str();
  }
  if (!(e = check_ids(c.phi_from, O, at(t, "phi_from"), "a controller")).empty()) return e;
  if (!(e = check_ids(c.phi_to, O, at(t, "phi_to"), "a controller")).empty()) return e;
  for (std::size_t i = 0; i < c.phi_from.size(); ++i) {
    if (c.phi_count[i] <= 0) {
      os << at(t, "phi_count") << "entry " << i << " is " << c.phi_count[i]
         << ", expected a count > 0";
      return os.str();
    }
    if (i > 0 && std::make_pair(c.phi_from[i - 1], c.phi_to[i - 1]) >=
                     std::make_pair(c.phi_from[i], c.phi_to[i])) {
      os << at(t, "phi_from") << "transition " << i << " (" << c.phi_from[i] << " -> "
         << c.phi_to[i] << ") does not follow transition " << i - 1 << " (" << c.phi_from[i - 1]
         << " -> " << c.phi_to[i - 1] << "); expected (from, to) strictly increasing";
      return os.str();
    }
  }

  const std::string oo = at(t, "omega_offsets");
  if (static_cast<std::int64_t>(c.omega_offsets.size()) != O + 1) {
    os << oo << c.omega_offsets.size() << " offsets, expected oriented controllers + 1 (" << O + 1
       << ")";
    return os.str();
  }
  if (!(e = check_offsets(c.omega_offsets, c.omega.size(), oo, "omega")).empty()) return e;
  if (!(e = check_ids(c.omega, O, at(t, "omega"), "a controller")).empty()) return e;

  for (const auto& [field, v] :
       {std::pair<const char*, std::int32_t>{"candidate_budget", c.candidate_budget},
        {"cold_budget", c.cold_budget}})
    if (v < 0) {
      os << at(t, field) << v << ", expected a count of checks >= 0 (0: not recorded)";
      return os.str();
    }

  if (!(e = sized(t, "cold_order", c.cold_order.size(), O, o_text)).empty()) return e;
  std::vector<char> listed(static_cast<std::size_t>(O), 0);
  for (std::size_t i = 0; i < c.cold_order.size(); ++i) {
    const std::int32_t o = c.cold_order[i];
    if (o < 0 || o >= O || listed[static_cast<std::size_t>(o)]) {
      os << at(t, "cold_order") << "entry " << i << " is " << o << ", expected a permutation of 0.."
         << O - 1 << (o >= 0 && o < O ? " (listed twice)" : " (out of range)");
      return os.str();
    }
    listed[static_cast<std::size_t>(o)] = 1;
  }
  return {};
}

std::string validate_tables(const DatabaseData& data, const BlockStructure& blocks,
                            const ParameterLayout& layout) {
  std::ostringstream os;
  if (data.tables.size() != blocks.tables.size()) {
    os << "tables: " << data.tables.size()
       << " tables, expected one per block class of the problem (" << blocks.tables.size() << ")";
    return os.str();
  }
  for (std::size_t t = 0; t < data.tables.size(); ++t) {
    const ControllerTableData& c = data.tables[t];
    std::string e = check_table_structure(c, t, layout);
    if (!e.empty()) return e;
    const BlockStructure::Table& bt = blocks.tables[t];
    const BlockStructure::Block& rep = blocks.blocks[static_cast<std::size_t>(bt.representative)];
    if (static_cast<std::size_t>(c.table_rows) != rep.rows.size()) {
      os << at(t, "table_rows") << c.table_rows << ", expected the rows of block class " << t
         << " (" << rep.rows.size() << ")";
      return os.str();
    }
    if (static_cast<std::size_t>(c.table_vars) != rep.vars.size()) {
      os << at(t, "table_vars") << c.table_vars << ", expected the variables of block class " << t
         << " (" << rep.vars.size() << ")";
      return os.str();
    }
    if (c.mirror.size() != bt.mirror.size() ||
        !std::equal(c.mirror.begin(), c.mirror.end(), bt.mirror.begin())) {
      os << at(t, "mirror");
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
      if (b < 0 || static_cast<std::size_t>(b) >= blocks.blocks.size() ||
          blocks.blocks[static_cast<std::size_t>(b)].table != static_cast<int>(t)) {
        os << at(t, "witness_block") << "entry " << i << " is " << b
           << ", expected a block of class " << t << " (one of " << blocks.blocks.size()
           << " blocks)";
        return os.str();
      }
    }
    // Finite values (a loaded file has passed the schema's finiteness check already; data
    // built in memory has not).
    for (const auto& [field, v] :
         {std::pair<const char*, const std::vector<double>*>{"matrices", &c.matrices},
          {"witness_theta", &c.witness_theta},
          {"witness_bounds", &c.witness_bounds},
          {"importance", &c.importance}})
      if (!all_finite(*v)) return at(t, field) + "non-finite value, expected finite numbers";
    // M_a must be symmetric positive definite for the check to mean anything: it is
    // (Gamma_a H^-1 Gamma_a')^-1 of independent rows, and a negated, indefinite or zero one
    // turns the multiplier sign test upside down.
    for (std::int64_t k = 0; k < c.entries(); ++k) {
      const auto i = static_cast<std::size_t>(k);
      const auto na = static_cast<Index>(c.active_offsets[i + 1] - c.active_offsets[i]);
      if (na == 0) continue;
      const Eigen::Map<const Mat> M(c.matrices.data() + c.matrix_offsets[i], na, na);
      if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1 + M.cwiseAbs().maxCoeff())) {
        os << at(t, "matrices") << "entry " << k << " is not symmetric";
        return os.str();
      }
      if (Eigen::LLT<Mat>(M).info() != Eigen::Success) {
        os << at(t, "matrices") << "entry " << k
           << " is not positive definite, expected M_a = (Gamma_a H^-1 Gamma_a')^-1 of linearly "
              "independent rows";
        return os.str();
      }
    }
  }
  return {};
}

}  // namespace epc
