#include "epc/db/database.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <sstream>
#include <tuple>

#include "epc/db/problem_hash.hpp"
#include "epc/db/table_checks.hpp"
#include "epc/mpc/limits.hpp"

namespace epc {
namespace {

std::string table_error(std::size_t t, const char* field, const std::string& what) {
  std::ostringstream os;
  os << "tables[" << t << "]." << field << ": " << what;
  return os.str();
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

// FNV-1a over the rows of a sorted active set: the key of Database::find_controller.
std::uint64_t set_hash(const int* rows, int n) {
  std::uint64_t h = 1469598103934665603ull;
  for (int i = 0; i < n; ++i) {
    h ^= static_cast<std::uint32_t>(rows[i]);
    h *= 1099511628211ull;
  }
  h ^= static_cast<std::uint64_t>(n) << 32;
  return h * 1099511628211ull;
}

// The fewest leading entries of `weights` (in order) holding at least `share` of their sum,
// at least 1, and the share they hold; {1, 1} when the sum is zero.
std::pair<int, double> leading_share(const std::vector<double>& weights, double share) {
  double total = 0.0;
  for (double w : weights) total += w;
  if (!(total > 0.0)) return {1, 1.0};
  double acc = 0.0;
  for (std::size_t k = 0; k < weights.size(); ++k) {
    acc += weights[k];
    // The comparison tolerates the rounding of the running sum: a share reached exactly in
    // exact arithmetic is reached here.
    if (acc >= share * total * (1.0 - 1e-12))
      return {std::max(1, static_cast<int>(k + 1)), acc / total};
  }
  return {std::max(1, static_cast<int>(weights.size())), 1.0};
}

// The query's layout of a table (PackedTable): records in chains along Omega.
PackedTable pack_table(const ControllerTableData& tb) {
  PackedTable p;
  const int O = static_cast<int>(tb.oriented());
  std::vector<char> placed(static_cast<std::size_t>(O), 0);
  for (int o0 : tb.cold_order) {
    int o = o0;
    while (o >= 0 && !placed[static_cast<std::size_t>(o)]) {
      placed[static_cast<std::size_t>(o)] = 1;
      p.order.push_back(o);
      int next = -1;
      for (int64_t k = tb.omega_offsets[static_cast<std::size_t>(o)];
           k < tb.omega_offsets[static_cast<std::size_t>(o) + 1] && next < 0; ++k) {
        const int s = tb.omega[static_cast<std::size_t>(k)];
        if (!placed[static_cast<std::size_t>(s)]) next = s;
      }
      o = next;
    }
  }
  p.head.assign(static_cast<std::size_t>(O), 0);
  for (int o : p.order) {
    const bool sym = tb.symmetric();
    const auto e = static_cast<std::size_t>(sym ? o / 2 : o);
    const bool mirrored = sym && (o % 2) == 1;
    const int64_t r0 = tb.active_offsets[e], r1 = tb.active_offsets[e + 1];
    const int64_t s0 = tb.omega_offsets[static_cast<std::size_t>(o)];
    const int64_t s1 = tb.omega_offsets[static_cast<std::size_t>(o) + 1];
    p.head[static_cast<std::size_t>(o)] = static_cast<int32_t>(p.ints.size());
    p.ints.push_back(static_cast<int32_t>(r1 - r0));
    p.ints.push_back(static_cast<int32_t>(s1 - s0));
    p.ints.push_back(static_cast<int32_t>(p.mats.size()));
    for (int64_t i = r0; i < r1; ++i) {
      const int r = tb.active_rows[static_cast<std::size_t>(i)];
      p.ints.push_back(mirrored ? tb.mirror[static_cast<std::size_t>(r)] : r);
    }
    for (int64_t k = s0; k < s1; ++k) p.ints.push_back(tb.omega[static_cast<std::size_t>(k)]);
    p.mats.insert(p.mats.end(), tb.matrices.begin() + tb.matrix_offsets[e],
                  tb.matrices.begin() + tb.matrix_offsets[e + 1]);
  }
  return p;
}

}  // namespace

CandidateBudget derive_candidate_budgets(const ControllerTableData& tb, double coverage) {
  CandidateBudget b;
  const std::size_t O = static_cast<std::size_t>(std::max<int64_t>(0, tb.oriented()));
  if (O == 0 || tb.cold_order.size() != O || tb.visits.size() != O ||
      tb.omega_offsets.size() != O + 1) {
    b.markov_share = b.cold_share = 1.0;
    return b;
  }
  // Visits in the cold order: the Markov budget without transitions, and the cold share.
  std::vector<double> cold(O);
  for (std::size_t k = 0; k < O; ++k)
    cold[k] = static_cast<double>(
        std::max<int64_t>(0, tb.visits[static_cast<std::size_t>(tb.cold_order[k])]));
  // The position at which the query reaches each recorded transition j -> i: its rank in
  // Omega(j), or after Omega(j) its place in the cold order among the controllers Omega(j)
  // does not list (the query skips those it checked already).
  std::vector<int> cold_pos(O, 0);
  for (std::size_t k = 0; k < O; ++k)
    cold_pos[static_cast<std::size_t>(tb.cold_order[k])] = static_cast<int>(k);
  std::vector<double> at_rank(O, 0.0);
  std::vector<int> rank_in_omega(O, -1);
  std::size_t p = 0;
  const std::size_t np = tb.phi_from.size();
  while (p < np) {
    const int j = tb.phi_from[p];
    const auto ju = static_cast<std::size_t>(j);
    const int64_t o0 = tb.omega_offsets[ju], o1 = tb.omega_offsets[ju + 1];
    for (int64_t k = o0; k < o1; ++k)
      rank_in_omega[static_cast<std::size_t>(tb.omega[static_cast<std::size_t>(k)])] =
          static_cast<int>(k - o0);
    for (; p < np && tb.phi_from[p] == j; ++p) {
      const int i = tb.phi_to[p];
      int rank = rank_in_omega[static_cast<std::size_t>(i)];
      if (rank < 0) {
        const int c = cold_pos[static_cast<std::size_t>(i)];
        int before = 0;  // Omega(j) entries that the cold order lists before i
        for (int64_t k = o0; k < o1; ++k)
          before += cold_pos[static_cast<std::size_t>(tb.omega[static_cast<std::size_t>(k)])] < c;
        rank = static_cast<int>(o1 - o0) + c - before;
      }
      at_rank[static_cast<std::size_t>(std::min<int>(rank, static_cast<int>(O) - 1))] +=
          static_cast<double>(tb.phi_count[p]);
    }
    for (int64_t k = o0; k < o1; ++k)
      rank_in_omega[static_cast<std::size_t>(tb.omega[static_cast<std::size_t>(k)])] = -1;
  }
  double transitions = 0.0;
  for (double w : at_rank) transitions += w;
  if (transitions > 0.0)
    std::tie(b.markov, b.markov_share) = leading_share(at_rank, coverage);
  else
    std::tie(b.markov, b.markov_share) = leading_share(cold, coverage);
  b.markov = std::min(b.markov, static_cast<int>(O));
  b.cold = b.markov;
  double visits = 0.0, leading = 0.0;
  for (std::size_t k = 0; k < O; ++k) {
    visits += cold[k];
    if (k < static_cast<std::size_t>(b.cold)) leading += cold[k];
  }
  b.cold_share = visits > 0.0 ? leading / visits : 1.0;
  return b;
}

void record_candidate_budgets(DatabaseData& data) {
  for (ControllerTableData& tb : data.tables) {
    const CandidateBudget b = derive_candidate_budgets(tb);
    tb.candidate_budget = b.markov;
    tb.cold_budget = b.cold;
  }
}

std::string check_model_name(const std::string& model) {
  if (model == "outer_loop" || model == "inner_loop" || model == "full_state") return {};
  return "model: '" + model + "', expected outer_loop, inner_loop or full_state";
}

Vec hover_input_for(const std::string& model, const VehicleParams& vehicle, int nu) {
  Vec u = Vec::Zero(nu);
  if (model == "full_state" && nu > 0) u(0) = vehicle.mass * vehicle.gravity;
  return u;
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
  std::string err = check_model_name(data_.model);
  if (!err.empty()) return err;
  err = p.validate();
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

  // Budgets: recorded, or derived from the statistics; and the index of the stored sets.
  budget_.clear();
  derived_budget_.clear();
  set_index_.clear();
  packed_.clear();
  for (const ControllerTableData& tb : data_.tables) {
    derived_budget_.push_back(derive_candidate_budgets(tb));
    CandidateBudget b = derived_budget_.back();
    if (tb.candidate_budget > 0) b.markov = tb.candidate_budget;
    if (tb.cold_budget > 0) b.cold = tb.cold_budget;
    budget_.push_back(b);
    SetIndex ix;
    const int O = static_cast<int>(tb.oriented());
    ix.offsets.assign(1, 0);
    for (int o = 0; o < O; ++o) {
      const bool sym = tb.symmetric();
      const auto e = static_cast<std::size_t>(sym ? o / 2 : o);
      const bool mirrored = sym && (o % 2) == 1;
      const std::size_t begin = ix.rows.size();
      for (int64_t i = tb.active_offsets[e]; i < tb.active_offsets[e + 1]; ++i) {
        const int r = tb.active_rows[static_cast<std::size_t>(i)];
        ix.rows.push_back(mirrored ? tb.mirror[static_cast<std::size_t>(r)] : r);
      }
      std::sort(ix.rows.begin() + static_cast<std::ptrdiff_t>(begin), ix.rows.end());
      ix.offsets.push_back(static_cast<int64_t>(ix.rows.size()));
    }
    std::size_t slots = 2;
    while (slots < 2 * static_cast<std::size_t>(O)) slots *= 2;
    ix.slots.assign(slots, -1);
    for (int o = 0; o < O; ++o) {
      const int* rows = ix.rows.data() + ix.offsets[static_cast<std::size_t>(o)];
      const int n = static_cast<int>(ix.offsets[static_cast<std::size_t>(o) + 1] -
                                     ix.offsets[static_cast<std::size_t>(o)]);
      std::size_t k = set_hash(rows, n) & (slots - 1);
      // A set stored twice keeps its first (most important) id: what the query would reach.
      bool twice = false;
      while (ix.slots[k] >= 0 && !twice) {
        const int q = ix.slots[k];
        const int* qr = ix.rows.data() + ix.offsets[static_cast<std::size_t>(q)];
        const int qn = static_cast<int>(ix.offsets[static_cast<std::size_t>(q) + 1] -
                                        ix.offsets[static_cast<std::size_t>(q)]);
        twice = qn == n && std::equal(rows, rows + n, qr);
        if (!twice) k = (k + 1) & (slots - 1);
      }
      if (!twice) ix.slots[k] = o;
    }
    set_index_.push_back(std::move(ix));
    packed_.push_back(pack_table(tb));
    if (packed_.back().ints.size() > static_cast<std::size_t>(INT32_MAX) ||
        packed_.back().mats.size() > static_cast<std::size_t>(INT32_MAX))
      return table_error(budget_.size() - 1, "matrices", "too large for the query's layout");
  }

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

int Database::find_controller(int t, IndexSpan sorted_rows) const {
  const SetIndex& ix = set_index_[static_cast<std::size_t>(t)];
  const std::size_t mask = ix.slots.size() - 1;
  std::size_t k = set_hash(sorted_rows.data, sorted_rows.size) & mask;
  for (std::size_t probe = 0; probe <= mask; ++probe, k = (k + 1) & mask) {
    const int o = ix.slots[k];
    if (o < 0) return -1;
    const int64_t b = ix.offsets[static_cast<std::size_t>(o)];
    const int n = static_cast<int>(ix.offsets[static_cast<std::size_t>(o) + 1] - b);
    if (n == sorted_rows.size &&
        std::equal(sorted_rows.begin(), sorted_rows.end(), ix.rows.data() + b))
      return o;
  }
  return -1;
}

long Database::controllers() const {
  long n = 0;
  for (const ControllerTableData& tb : data_.tables) n += static_cast<long>(tb.oriented());
  return n;
}

}  // namespace epc
