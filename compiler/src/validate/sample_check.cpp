// The query against a fresh solve of the full QP at random parameters near the witnesses:
// wherever every block's KKT check passes (status kDatabase) the database's command and
// plan must be the QP optimum (architecture notes: "this is testable on random
// parameters, so test it").
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "epc/db/query.hpp"
#include "epc/qp/dual_active_set.hpp"
#include "validate/checks.hpp"

namespace epc::compiler::detail {
void check_samples(const Database& db, const ValidateOptions& options, std::uint64_t seed,
                   Tally& tally, long& hits, long& fallbacks) {
  const ParameterLayout& l = db.layout();
  std::vector<std::pair<int, long>> witnesses;  // (table, entry)
  const auto& tables = db.data().tables;
  for (int t = 0; t < static_cast<int>(tables.size()); ++t)
    for (long e = 0; e < tables[static_cast<std::size_t>(t)].entries(); ++e)
      witnesses.push_back({t, e});
  if (witnesses.empty() || options.samples <= 0) return;

  const CondensedMpc& mpc = db.mpc();
  DualActiveSetQp solver(mpc.n(), mpc.m());
  if (!solver.setup(mpc.H(), mpc.Gamma())) {
    tally.fail(offender(db, -1, -1, HUGE_VAL, options.tolerances.plan,
                        "the full QP cannot be set up (H not positive definite)"));
    return;
  }
  QueryWorkspace ws(db);
  QueryOptions qo;
  qo.want_plan = true;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_int_distribution<std::size_t> pick(0, witnesses.size() - 1);
  Vec u0(mpc.nu()), h(mpc.n()), gamma(mpc.m());
  for (long k = 0; k < options.samples; ++k) {
    const auto [t, e] = witnesses[pick(rng)];
    const ControllerTableData& tb = tables[static_cast<std::size_t>(t)];
    const auto ue = static_cast<std::size_t>(e);
    Vec theta = Eigen::Map<const Vec>(
        tb.witness_theta.data() + ue * static_cast<std::size_t>(l.theta_size()), l.theta_size());
    const Vec g = Eigen::Map<const Vec>(
        tb.witness_bounds.data() + ue * static_cast<std::size_t>(l.bound_size()), l.bound_size());
    const double floor = 1e-3 * std::max(theta.cwiseAbs().maxCoeff(), 1e-3);
    for (Index i = 0; i < theta.size(); ++i)
      theta(i) += options.perturbation * std::max(std::abs(theta(i)), floor) * normal(rng);
    MpcParameters p;
    l.unstack(theta, g, p);

    ws.reset();  // every sample on its own: the answer must not depend on the sample order
    const QueryResult q = ws.query(p, qo, u0);
    if (q.status != QueryStatus::kDatabase) {
      ++fallbacks;
      continue;
    }
    ++hits;
    mpc.linear_term(p, h);
    mpc.bounds(p, gamma);
    const std::string where = "sample " + std::to_string(k) + " near the witness of table " +
                              std::to_string(t) + " entry " + std::to_string(e);
    if (solver.solve(h, gamma) != QpStatus::kOptimal) {
      tally.fail(offender(db, t, k, HUGE_VAL, options.tolerances.plan,
                          where + ": the database answered but the QP solver reports " +
                              to_string(solver.status())));
      continue;
    }
    const Vec& U = solver.solution();
    const double scale = std::max(1.0, U.cwiseAbs().maxCoeff());
    const double plan_err = (ws.plan() - U).cwiseAbs().maxCoeff() / scale;
    const double u0_err = (u0 - U.head(mpc.nu())).cwiseAbs().maxCoeff() / scale;
    const double err = std::max(plan_err, u0_err);
    const bool ok = std::isfinite(err) && err <= options.tolerances.plan;
    tally.add(ok, err,
              offender(db, t, k, err, options.tolerances.plan,
                       where + ": database plan vs the QP optimum (relative)"));
  }
}

}  // namespace epc::compiler::detail
