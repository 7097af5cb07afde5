#include "epc/compiler/explore/miss_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "epc/compiler/config.hpp"

namespace epc::compiler {
namespace {

std::vector<std::string> input_labels(const std::string& model, int nu) {
  if (model == "outer_loop") return {"ax", "ay", "az"};
  if (model == "inner_loop") return {"tau_x", "tau_y", "tau_z"};
  if (model == "full_state") return {"F", "tau_x", "tau_y", "tau_z"};
  std::vector<std::string> names;
  for (int i = 0; i < nu; ++i) names.push_back("u" + std::to_string(i));
  return names;
}

std::string label(const std::vector<std::string>& names, int i, const char* fallback) {
  if (i >= 0 && static_cast<std::size_t>(i) < names.size())
    return names[static_cast<std::size_t>(i)];
  return std::string(fallback) + std::to_string(i);
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// Whether the model's states 3..5 are the velocity (world frame, or the yaw-aligned frame of
// the full-state parameters: the bound rows are the same on every axis pair there).
bool has_velocity_states(const std::string& model) {
  return model == "outer_loop" || model == "full_state";
}

}  // namespace

bool ControllerViolation::applies(const KktTolerances& tol) const {
  if (controller < 0) return false;
  for (const RowViolation& r : rows)
    if (r.amount > (r.dual ? tol.dual : tol.primal)) return false;
  return true;
}

MissAnalysis::MissAnalysis(const Database& db, const KktTolerances& tolerances)
    : db_(&db), tol_(tolerances) {
  const MpcProblem& p = db.data().problem;
  const std::vector<std::string> states = state_names(db.data().model);
  const std::vector<std::string> inputs = input_labels(db.data().model, p.nu);
  // Rows of Gamma in its order (eq. 2.30): every step's state rows, then every step's input
  // rows; CondensedMpc::rows() carries the same metadata in the same order.
  const std::vector<ConstraintRow>& rows = db.mpc().rows();
  const Vec gx = p.stacked_gx(), gu = p.stacked_gu();
  const int mx = db.mpc().mx();
  std::vector<int> index_in_step(rows.size(), 0);
  {
    std::size_t r = 0;
    for (const auto* side : {&p.state_rows, &p.input_rows})
      for (const auto& step : *side)
        for (std::size_t i = 0; i < step.size() && r < rows.size(); ++i, ++r)
          index_in_step[r] = static_cast<int>(i);
  }
  names_.resize(rows.size());
  kinds_.resize(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const ConstraintRow& row = rows[r];
    const bool state = row.side == ConstraintSide::kState;
    const double bound = state ? gx(static_cast<Index>(r)) : gu(static_cast<Index>(r) - mx);
    const std::string at = std::string(state ? " at x_" : " at u_") + std::to_string(row.step);
    if (row.box_index >= 0) {
      const std::string var =
          state ? label(states, row.box_index, "x") : label(inputs, row.box_index, "u");
      const bool upper = row.box_sign > 0;
      kinds_[r] = var + (upper ? " upper" : " lower");
      names_[r] = var + (upper ? " <= " : " >= ") + number(upper ? bound : -bound) + at;
    } else {
      kinds_[r] =
          std::string(state ? "state row " : "input row ") + std::to_string(index_in_step[r]);
      names_[r] = kinds_[r] + " <= " + number(bound) + at;
    }
  }
}

int MissAnalysis::row_step(int row) const {
  return db_->mpc().rows()[static_cast<std::size_t>(row)].step;
}

double MissAnalysis::evaluate(int block, int controller, const LawWorkspace& ws,
                              std::vector<int>& rows, Vec& lambda, Vec& primal,
                              std::vector<char>& mask, ControllerViolation* out) const {
  const BlockStructure::Block& blk = db_->blocks().blocks[static_cast<std::size_t>(block)];
  const ControllerTableData& tb = db_->table(blk.table);
  const ParametricQp& qp = db_->block_qp(block);
  const ControllerView view = db_->controller(blk.table, controller);
  const int na = view.rows.size;
  rows.resize(static_cast<std::size_t>(na));
  for (int i = 0; i < na; ++i) {
    const int r = view.rows[i];
    rows[static_cast<std::size_t>(i)] = view.mirrored ? tb.mirror[static_cast<std::size_t>(r)] : r;
  }
  // lambda_a = M_a s_a (eq. 2.31-2.32 in the compact form).
  const Eigen::Map<const Mat> M(view.M, na, na);
  Vec sa(na);
  for (int i = 0; i < na; ++i) sa(i) = ws.s(rows[static_cast<std::size_t>(i)]);
  lambda = M * sa;
  const int m = qp.m();
  // G_{:,a} lambda_a, accumulated by columns (G is column-major).
  primal = ws.s;
  for (int i = 0; i < na; ++i) primal -= lambda(i) * qp.G().col(rows[static_cast<std::size_t>(i)]);
  double worst = -std::numeric_limits<double>::infinity();
  mask.assign(static_cast<std::size_t>(m), 0);
  for (int i = 0; i < na; ++i) {
    const int r = rows[static_cast<std::size_t>(i)];
    mask[static_cast<std::size_t>(r)] = 1;
    const double d = -lambda(i);
    // NaN (a corrupted law) counts as the worst possible violation.
    const double v = std::isnan(d) ? std::numeric_limits<double>::infinity() : d;
    worst = std::max(worst, v);
    if (out && v > tol_.dual) out->rows.push_back({blk.rows[static_cast<std::size_t>(r)], true, v});
  }
  for (int j = 0; j < m; ++j) {
    if (mask[static_cast<std::size_t>(j)]) continue;
    const double p = std::isnan(primal(j)) ? std::numeric_limits<double>::infinity() : primal(j);
    worst = std::max(worst, p);
    if (out && p > tol_.primal)
      out->rows.push_back({blk.rows[static_cast<std::size_t>(j)], false, p});
  }
  if (out) {
    out->block = block;
    out->table = blk.table;
    out->controller = controller;
    out->worst = worst;
    out->active.clear();
    for (int r : rows) out->active.push_back(blk.rows[static_cast<std::size_t>(r)]);
    std::stable_sort(
        out->rows.begin(), out->rows.end(),
        [](const RowViolation& a, const RowViolation& b) { return a.amount > b.amount; });
  }
  return worst;
}

ControllerViolation MissAnalysis::violation(int block, int controller,
                                            const MpcParameters& p) const {
  const ParametricQp& qp = db_->block_qp(block);
  LawWorkspace ws(qp);
  qp.prepare(p, ws);
  std::vector<int> rows;
  Vec lambda, primal;
  std::vector<char> mask;
  ControllerViolation out;
  evaluate(block, controller, ws, rows, lambda, primal, mask, &out);
  return out;
}

ControllerViolation MissAnalysis::nearest(int block, const MpcParameters& p) const {
  const BlockStructure::Block& blk = db_->blocks().blocks[static_cast<std::size_t>(block)];
  const int n = static_cast<int>(db_->table(blk.table).oriented());
  ControllerViolation out;
  out.block = block;
  out.table = blk.table;
  if (n == 0) return out;
  const ParametricQp& qp = db_->block_qp(block);
  LawWorkspace ws(qp);
  qp.prepare(p, ws);
  std::vector<int> rows;
  Vec lambda, primal;
  std::vector<char> mask;
  int best = 0;
  double best_worst = std::numeric_limits<double>::infinity();
  for (int o = 0; o < n; ++o) {
    const double w = evaluate(block, o, ws, rows, lambda, primal, mask, nullptr);
    if (w < best_worst) {
      best_worst = w;
      best = o;
    }
  }
  evaluate(block, best, ws, rows, lambda, primal, mask, &out);
  return out;
}

BoundUse MissAnalysis::velocity_use(const Vec3& v) const {
  BoundUse use;
  const MpcProblem& p = db_->data().problem;
  if (!has_velocity_states(db_->data().model) || p.state_rows.empty()) return use;
  double upper[3], lower[3];
  for (int i = 0; i < 3; ++i) {
    upper[i] = std::numeric_limits<double>::infinity();
    lower[i] = -std::numeric_limits<double>::infinity();
  }
  for (std::size_t r = 0; r < p.state_rows[0].size(); ++r) {
    const ConstraintRow& row = p.state_rows[0][r];
    const int i = row.box_index - 3;
    if (i < 0 || i > 2) continue;
    const double b = p.gx[0](static_cast<Index>(r));
    if (row.box_sign > 0) upper[i] = std::min(upper[i], b);
    if (row.box_sign < 0) lower[i] = std::max(lower[i], -b);
  }
  for (int i = 0; i < 3; ++i) {
    const double bound = v(i) >= 0 ? upper[i] : lower[i];
    if (!std::isfinite(bound) || bound == 0.0 || (bound > 0) != (v(i) >= 0)) continue;
    const double ratio = v(i) / bound;
    if (!use.bounded() || ratio > use.ratio) {
      use.ratio = ratio;
      use.axis = i;
      use.value = v(i);
      use.bound = bound;
    }
  }
  return use;
}

BoundUse MissAnalysis::acceleration_use(const Vec3& a) const {
  BoundUse use;
  const MpcProblem& p = db_->data().problem;
  const std::string& model = db_->data().model;
  if (p.input_rows.empty()) return use;
  const Vec& lo = db_->input_lower();
  const Vec& hi = db_->input_upper();
  if (model == "outer_loop") {
    for (int i = 0; i < 3 && i < lo.size(); ++i) {
      const double bound = a(i) >= 0 ? hi(i) : lo(i);
      if (!std::isfinite(bound) || bound == 0.0 || (bound > 0) != (a(i) >= 0)) continue;
      const double ratio = a(i) / bound;
      if (!use.bounded() || ratio > use.ratio) {
        use.ratio = ratio;
        use.axis = i;
        use.value = a(i);
        use.bound = bound;
      }
    }
  } else if (model == "full_state" && hi.size() > 0 && std::isfinite(hi(0)) && hi(0) > 0) {
    // The full-state QP's thrust input is the vertical thrust (docs/full_state.md).
    const VehicleParams& v = db_->data().vehicle;
    use.value = v.mass * (a(2) + v.gravity);
    use.bound = hi(0);
    use.ratio = use.value / use.bound;
    use.axis = 0;
  }
  return use;
}

}  // namespace epc::compiler
