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
  if (!check_model_name(db.model).empty())
    return base + ": attribute model is '" + db.model +
           "', expected outer_loop, inner_loop or full_state";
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

namespace {

// The runtime's table messages read "tables[T].FIELD: ..." (FIELD the table's dataset) or
// "tables: ..."; here they point at the dataset's path in the file.
std::string at_path(const DatabaseData& db, const std::string& e) {
  if (e.rfind("tables[", 0) == 0) {
    const std::size_t close = e.find("].");
    const std::size_t colon = e.find(": ", close);
    if (close != std::string::npos && colon != std::string::npos)
      return database_path(db.name) + "/tables/" + e.substr(7, close - 7) + "/" +
             e.substr(close + 2, colon - close - 2) + e.substr(colon);
  }
  if (e.rfind("tables: ", 0) == 0) return database_path(db.name) + "/" + e;
  return database_path(db.name) + ": " + e;
}

}  // namespace

std::string check_tables(const DatabaseData& db, std::uint64_t max_condensed_bytes) {
  const MpcProblem& p = db.problem;
  ParameterLayout layout;
  layout.nx = p.nx;
  layout.nu = p.nu;
  layout.N = p.N;
  layout.mx = p.state_constraint_count();
  layout.mu = p.input_constraint_count();
  // The rules that need no condensed problem first: an untrusted file with broken tables is
  // refused before anything is built for it.
  for (std::size_t t = 0; t < db.tables.size(); ++t) {
    const std::string e = check_table_structure(db.tables[t], t, layout);
    if (!e.empty()) return at_path(db, e);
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
  // Then every rule Database::create applies (the block classes, finite values, every cached
  // M_a symmetric positive definite), so that a file that loads also builds.
  const CondensedMpc mpc(p);
  const std::string e = validate_tables(db, decompose(mpc), layout);
  return e.empty() ? std::string() : at_path(db, e);
}

}  // namespace epc::io::detail
