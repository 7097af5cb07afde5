#include "epc/db/database.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "epc/db/problem_hash.hpp"
#include "epc/mpc/limits.hpp"

namespace epc {
namespace {

std::string table_error(std::size_t t, const char* field, const std::string& what) {
  std::ostringstream os;
  os << "tables[" << t << "]." << field << ": " << what;
  return os.str();
}

bool all_finite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// Offsets must start at 0, never decrease and end at `total`.
bool offsets_ok(const std::vector<int64_t>& off, std::size_t total) {
  if (off.empty() || off.front() != 0) return false;
  for (std::size_t i = 1; i < off.size(); ++i)
    if (off[i] < off[i - 1]) return false;
  return static_cast<std::size_t>(off.back()) == total;
}

MpcProblem truncate(const MpcProblem& p, int Nf) {
  MpcProblem f = MpcProblem::create(p.A, p.B, Nf, p.dt);
  for (int k = 0; k < Nf; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    f.Q[ks] = p.Q[ks];
    f.R[ks] = p.R[ks];
    f.Gx[ks] = p.Gx[ks];
    f.Gu[ks] = p.Gu[ks];
    f.gx[ks] = p.gx[ks];
    f.gu[ks] = p.gu[ks];
    f.state_rows[ks] = p.state_rows[ks];
    f.input_rows[ks] = p.input_rows[ks];
  }
  return f;
}

}  // namespace

Vec hover_input_for(const std::string& model, const VehicleParams& vehicle, int nu) {
  Vec u = Vec::Zero(nu);
  if (model == "full_state" && nu > 0) u(0) = vehicle.mass * vehicle.gravity;
  return u;
}

std::string validate_tables(const DatabaseData& data, const BlockStructure& blocks,
                            const ParameterLayout& layout) {
  if (data.tables.size() != blocks.tables.size()) {
    std::ostringstream os;
    os << "tables: the problem decomposes into " << blocks.tables.size()
       << " block classes, the database has " << data.tables.size() << " tables";
    return os.str();
  }
  const std::size_t ts = static_cast<std::size_t>(layout.theta_size());
  const std::size_t gs = static_cast<std::size_t>(layout.bound_size());
  for (std::size_t t = 0; t < data.tables.size(); ++t) {
    const ControllerTableData& tb = data.tables[t];
    const BlockStructure::Block& rep =
        blocks.blocks[static_cast<std::size_t>(blocks.tables[t].representative)];
    if (tb.table_rows != static_cast<int>(rep.rows.size()))
      return table_error(t, "table_rows", "expected " + std::to_string(rep.rows.size()));
    if (tb.table_vars != static_cast<int>(rep.vars.size()))
      return table_error(t, "table_vars", "expected " + std::to_string(rep.vars.size()));
    const std::vector<int>& mirror = blocks.tables[t].mirror;
    if (tb.mirror.size() != mirror.size() ||
        !std::equal(mirror.begin(), mirror.end(), tb.mirror.begin()))
      return table_error(t, "mirror", "differs from the problem's sign symmetry");
    if (!offsets_ok(tb.active_offsets, tb.active_rows.size()))
      return table_error(t, "active_offsets", "expected offsets from 0 to the size of active_rows");
    const std::size_t E = tb.active_offsets.size() - 1;
    if (tb.matrix_offsets.size() != E + 1 || tb.matrix_offsets.front() != 0)
      return table_error(t, "matrix_offsets", "expected E + 1 offsets from 0");
    for (std::size_t e = 0; e < E; ++e) {
      const int64_t na = tb.active_offsets[e + 1] - tb.active_offsets[e];
      if (na > tb.table_vars)
        return table_error(t, "active_rows",
                           "entry " + std::to_string(e) + " has more rows than variables");
      if (tb.matrix_offsets[e + 1] - tb.matrix_offsets[e] != na * na)
        return table_error(t, "matrix_offsets", "entry " + std::to_string(e) + " is not na^2 long");
      std::vector<char> seen(static_cast<std::size_t>(tb.table_rows), 0);
      for (int64_t i = tb.active_offsets[e]; i < tb.active_offsets[e + 1]; ++i) {
        const int32_t r = tb.active_rows[static_cast<std::size_t>(i)];
        if (r < 0 || r >= tb.table_rows || seen[static_cast<std::size_t>(r)])
          return table_error(
              t, "active_rows",
              "entry " + std::to_string(e) + ": rows must be distinct in [0, table_rows)");
        seen[static_cast<std::size_t>(r)] = 1;
      }
    }
    if (static_cast<std::size_t>(tb.matrix_offsets.back()) != tb.matrices.size())
      return table_error(t, "matrices", "size disagrees with matrix_offsets");
    if (!all_finite(tb.matrices)) return table_error(t, "matrices", "non-finite value");
    // M_a must be symmetric positive definite for the check to mean anything: it is
    // (Gamma_a H^-1 Gamma_a')^-1 of independent rows, and a negated, indefinite or zero one
    // turns the multiplier sign test upside down.
    for (std::size_t e = 0; e < E; ++e) {
      const auto na = static_cast<Index>(tb.active_offsets[e + 1] - tb.active_offsets[e]);
      if (na == 0) continue;
      const Eigen::Map<const Mat> M(tb.matrices.data() + tb.matrix_offsets[e], na, na);
      if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1 + M.cwiseAbs().maxCoeff()))
        return table_error(t, "matrices", "entry " + std::to_string(e) + " is not symmetric");
      if (Eigen::LLT<Mat>(M).info() != Eigen::Success)
        return table_error(t, "matrices",
                           "entry " + std::to_string(e) +
                               " is not positive definite, expected M_a = (Gamma_a H^-1 "
                               "Gamma_a')^-1 of linearly independent rows");
    }
    if (tb.witness_theta.size() != E * ts)
      return table_error(t, "witness_theta", "expected E x " + std::to_string(ts));
    if (tb.witness_bounds.size() != E * gs)
      return table_error(t, "witness_bounds", "expected E x " + std::to_string(gs));
    if (!all_finite(tb.witness_theta) || !all_finite(tb.witness_bounds))
      return table_error(t, "witness_theta", "non-finite value");
    if (tb.witness_block.size() != E || tb.witness_mirrored.size() != E)
      return table_error(t, "witness_block", "expected E entries");
    for (std::size_t e = 0; e < E; ++e) {
      const int32_t b = tb.witness_block[e];
      if (b < 0 || b >= static_cast<int32_t>(blocks.blocks.size()) ||
          blocks.blocks[static_cast<std::size_t>(b)].table != static_cast<int>(t))
        return table_error(t, "witness_block",
                           "entry " + std::to_string(e) + " names no block of this table");
      if (tb.witness_mirrored[e] != 0 && (tb.witness_mirrored[e] != 1 || !tb.symmetric()))
        return table_error(t, "witness_mirrored", "expected 0, or 1 on a symmetric table");
    }
    const std::size_t O = static_cast<std::size_t>(tb.oriented());
    if (tb.visits.size() != O || tb.importance.size() != O)
      return table_error(t, "visits",
                         "expected one entry per oriented controller (" + std::to_string(O) + ")");
    if (!all_finite(tb.importance)) return table_error(t, "importance", "non-finite value");
    if (tb.phi_from.size() != tb.phi_to.size() || tb.phi_from.size() != tb.phi_count.size())
      return table_error(t, "phi_from", "phi_from, phi_to and phi_count differ in length");
    for (std::size_t i = 0; i < tb.phi_from.size(); ++i) {
      if (tb.phi_from[i] < 0 || static_cast<std::size_t>(tb.phi_from[i]) >= O || tb.phi_to[i] < 0 ||
          static_cast<std::size_t>(tb.phi_to[i]) >= O || tb.phi_count[i] <= 0)
        return table_error(t, "phi_from", "transition " + std::to_string(i) + " out of range");
    }
    if (!offsets_ok(tb.omega_offsets, tb.omega.size()) || tb.omega_offsets.size() != O + 1)
      return table_error(t, "omega_offsets", "expected O + 1 offsets from 0 to the size of omega");
    for (int32_t o : tb.omega)
      if (o < 0 || static_cast<std::size_t>(o) >= O)
        return table_error(t, "omega", "id out of range");
    if (tb.cold_order.size() != O) return table_error(t, "cold_order", "expected O entries");
    std::vector<char> seen(O, 0);
    for (int32_t o : tb.cold_order) {
      if (o < 0 || static_cast<std::size_t>(o) >= O || seen[static_cast<std::size_t>(o)])
        return table_error(t, "cold_order", "expected a permutation of 0..O-1");
      seen[static_cast<std::size_t>(o)] = 1;
    }
  }
  return {};
}

std::unique_ptr<Database> Database::create(DatabaseData data, std::string* error,
                                           const DatabaseOptions& options) {
  std::unique_ptr<Database> db(new Database());
  db->data_ = std::move(data);
  const std::string err = db->build(options);
  if (!err.empty()) {
    if (error) *error = err;
    return nullptr;
  }
  return db;
}

std::string check_parameter_limits(const ParameterLimits& l) {
  const std::pair<const char*, double> limits[] = {
      {"reference", l.reference}, {"c", l.c}, {"uref", l.uref}, {"gx", l.gx}, {"gu", l.gu}};
  for (const auto& [name, v] : limits)
    if (!(v > 0.0))
      return std::string("limits.") + name + ": expected a positive magnitude (or +inf)";
  return {};
}

std::string Database::build(const DatabaseOptions& options) {
  const MpcProblem& p = data_.problem;
  std::string err = p.validate();
  if (!err.empty()) return "problem: " + err;
  err = data_.vehicle.validate();
  if (!err.empty()) return "vehicle: " + err;
  if (data_.fallback.horizon < 1 || data_.fallback.horizon > p.N)
    return "fallback.horizon: expected 1..N (" + std::to_string(p.N) + ")";
  if (!(data_.fallback.slack_weight > 0) ||
      !(data_.fallback.slack_weight <= kMaxFallbackSlackWeight)) {
    std::ostringstream os;
    os << "fallback.slack_weight: expected a penalty in (0, " << kMaxFallbackSlackWeight << "]";
    return os.str();
  }
  if (data_.fallback.max_iterations < 1 || data_.fallback.max_iterations > kMaxFallbackIterations)
    return "fallback.max_iterations: expected 1.." + std::to_string(kMaxFallbackIterations);
  err = check_parameter_limits(data_.limits);
  if (!err.empty()) return err;

  mpc_ = std::make_unique<CondensedMpc>(p);
  blocks_ = decompose(*mpc_);
  layout_ = ParameterLayout{p.nx, p.nu, p.N, mpc_->mx(), mpc_->mu()};
  err = validate_tables(data_, blocks_, layout_);
  if (!err.empty()) return err;
  hash_ = problem_hash(data_);
  block_qps_.clear();
  for (const BlockStructure::Block& b : blocks_.blocks)
    block_qps_.emplace_back(*mpc_, b.vars, b.rows);

  // Importance order of Alg. 1 (ties by id, so that the order is deterministic).
  importance_order_.assign(data_.tables.size(), {});
  for (std::size_t t = 0; t < data_.tables.size(); ++t) {
    std::vector<int>& ord = importance_order_[t];
    ord.resize(static_cast<std::size_t>(data_.tables[t].oriented()));
    std::iota(ord.begin(), ord.end(), 0);
    const auto& imp = data_.tables[t].importance;
    std::stable_sort(ord.begin(), ord.end(), [&](int a, int b) {
      return imp[static_cast<std::size_t>(a)] > imp[static_cast<std::size_t>(b)];
    });
  }

  // Input box of u_0 for clipping and the safe input.
  input_lower_ = Vec::Constant(p.nu, -std::numeric_limits<double>::infinity());
  input_upper_ = Vec::Constant(p.nu, std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < p.input_rows[0].size(); ++i) {
    const ConstraintRow& r = p.input_rows[0][i];
    if (r.box_index < 0) continue;
    const double b = p.gu[0](static_cast<Index>(i));
    if (r.box_sign > 0) input_upper_(r.box_index) = std::min(input_upper_(r.box_index), b);
    if (r.box_sign < 0) input_lower_(r.box_index) = std::max(input_lower_(r.box_index), -b);
  }
  safe_input_ = hover_input_for(data_.model, data_.vehicle, p.nu)
                    .cwiseMax(input_lower_)
                    .cwiseMin(input_upper_);

  // Fallback problem (eq. 2.36-2.37): first N~ steps, state rows soft.
  FallbackProblem& f = fallback_;
  const int Nf = data_.fallback.horizon;
  f.problem = truncate(p, Nf);
  f.mpc = std::make_unique<CondensedMpc>(f.problem);
  f.blocks = decompose(*f.mpc);
  f.block_qps.clear();
  f.soft_rows.clear();
  for (const BlockStructure::Block& b : f.blocks.blocks) {
    f.block_qps.emplace_back(*f.mpc, b.vars, b.rows);
    std::vector<int> soft;
    for (std::size_t i = 0; i < b.rows.size(); ++i)
      if (b.rows[i] < f.mpc->mx()) soft.push_back(static_cast<int>(i));
    f.soft_rows.push_back(std::move(soft));
  }
  f.theta_index.clear();
  for (int i = 0; i < Nf * p.nx; ++i) f.theta_index.push_back(i);
  for (int i = 0; i < p.nx; ++i) f.theta_index.push_back(p.N * p.nx + i);
  for (int i = 0; i < Nf * p.nu; ++i) f.theta_index.push_back(p.N * p.nx + p.nx + i);
  f.bound_index.clear();
  for (int i = 0; i < f.mpc->mx(); ++i) f.bound_index.push_back(i);  // steps 1..N~ come first
  for (int i = 0; i < f.mpc->mu(); ++i) f.bound_index.push_back(mpc_->mx() + i);
  f.block_of_first_input.assign(static_cast<std::size_t>(p.nu), -1);
  for (std::size_t b = 0; b < f.blocks.blocks.size(); ++b)
    for (int v : f.blocks.blocks[b].vars)
      if (v < p.nu) f.block_of_first_input[static_cast<std::size_t>(v)] = static_cast<int>(b);

  eform_.clear();
  if (options.eform_cache) {
    eform_.resize(blocks_.blocks.size());
    for (std::size_t b = 0; b < blocks_.blocks.size(); ++b) {
      const int t = blocks_.blocks[b].table;
      const ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
      for (int o = 0; o < tb.oriented(); ++o) {
        const ControllerView cv = controller(t, o);
        std::vector<int> rows(cv.rows.begin(), cv.rows.end());
        if (cv.mirrored)
          for (int& r : rows) r = tb.mirror[static_cast<std::size_t>(r)];
        eform_[b].emplace_back();
        if (!eform_[b].back().build(block_qps_[b], rows))
          return table_error(static_cast<std::size_t>(t), "active_rows",
                             "entry " + std::to_string(cv.entry) + " is linearly dependent");
      }
    }
  }
  return {};
}

ControllerView Database::controller(int t, int o) const {
  const ControllerTableData& tb = data_.tables[static_cast<std::size_t>(t)];
  ControllerView v;
  v.entry = tb.symmetric() ? o / 2 : o;
  v.mirrored = tb.symmetric() && (o % 2) == 1;
  const auto e = static_cast<std::size_t>(v.entry);
  v.rows = IndexSpan{tb.active_rows.data() + tb.active_offsets[e],
                     static_cast<int>(tb.active_offsets[e + 1] - tb.active_offsets[e])};
  v.M = tb.matrices.data() + tb.matrix_offsets[e];
  return v;
}

const EFormLaw& Database::eform(int b, int o) const {
  return eform_[static_cast<std::size_t>(b)][static_cast<std::size_t>(o)];
}

long Database::controllers() const {
  long n = 0;
  for (const ControllerTableData& tb : data_.tables) n += static_cast<long>(tb.oriented());
  return n;
}

}  // namespace epc
