// Each controller's witness re-solved by Ipopt, which shares no code or algorithm with the
// active-set solver that created it: the stored set must be the optimal one there (up to
// weakly active rows) and the law's plan the optimum.
#include <algorithm>
#include <cmath>
#include <string>

#include "epc/compiler/ipopt_qp.hpp"
#include "epc/control/affine_law.hpp"
#include "validate/checks.hpp"

namespace epc::compiler::detail {
namespace {

std::string row_list(const std::vector<int>& rows) {
  std::string s = "{";
  for (std::size_t k = 0; k < rows.size(); ++k) s += (k ? "," : "") + std::to_string(rows[k]);
  return s + "}";
}

}  // namespace

void check_witnesses(const Database& db, const ValidationTolerances& tol, Tally& tally) {
  const auto& tables = db.data().tables;
  const ParameterLayout& layout = db.layout();
  for (int t = 0; t < static_cast<int>(tables.size()); ++t) {
    const ControllerTableData& tb = tables[static_cast<std::size_t>(t)];
    for (long e = 0; e < tb.entries(); ++e) {
      const auto ue = static_cast<std::size_t>(e);
      const int b = tb.witness_block[ue];
      const ParametricQp& qp = db.block_qp(b);
      // The set as it was observed at the witness: stored rows, mirrored if seen mirrored.
      std::vector<int> rows = entry_rows(tb, e);
      if (tb.witness_mirrored[ue])
        for (int& r : rows) r = tb.mirror[static_cast<std::size_t>(r)];
      const auto na = static_cast<Index>(rows.size());
      const Eigen::Map<const Mat> M(tb.matrices.data() + tb.matrix_offsets[ue], na, na);

      LawWorkspace ws(qp);
      ws.theta = Eigen::Map<const Vec>(
          tb.witness_theta.data() + ue * static_cast<std::size_t>(layout.theta_size()),
          layout.theta_size());
      ws.g = Eigen::Map<const Vec>(
          tb.witness_bounds.data() + ue * static_cast<std::size_t>(layout.bound_size()),
          layout.bound_size());
      qp.gather(ws.theta, ws.g, ws);
      qp.unconstrained(ws);
      Vec h(qp.n());
      qp.linear_term(ws, h);
      const Vec gamma = ws.gamma;
      const IpoptQpResult ref = solve_qp_ipopt(qp.H(), h, qp.Gamma(), gamma, tol.ipopt);
      if (!ref.converged) {
        tally.fail(offender(db, t, e, HUGE_VAL, tol.plan,
                            "Ipopt did not solve the witness QP of block " + std::to_string(b) +
                                ": " + ref.message));
        continue;
      }
      // The law's plan at the witness (lambda_a = M_a s_a, U = U_unc - W_a lambda_a); the
      // tolerances only decide `applies`, which the comparison below replaces.
      const IndexSpan span{rows.data(), static_cast<int>(rows.size())};
      compact_check(qp, span, M, KktTolerances{HUGE_VAL, HUGE_VAL}, ws);
      compact_plan(qp, span, ws);

      // Strongly active rows must be in the set; every row of the set must be tight.
      const double lam_scale = std::max(1.0, ref.lambda.size() ? ref.lambda.maxCoeff() : 0.0);
      const Vec slack = qp.Gamma() * ref.u - gamma;
      std::vector<char> in_set(static_cast<std::size_t>(qp.m()), 0);
      for (int r : rows) in_set[static_cast<std::size_t>(r)] = 1;
      std::vector<int> missing, loose;
      for (int i = 0; i < qp.m(); ++i) {
        const bool strong = ref.lambda(i) > tol.multiplier * lam_scale;
        const bool tight = std::abs(slack(i)) <= tol.tight * std::max(1.0, std::abs(gamma(i)));
        if (strong && !in_set[static_cast<std::size_t>(i)]) missing.push_back(i);
        if (in_set[static_cast<std::size_t>(i)] && !tight) loose.push_back(i);
      }
      const double u_scale = std::max(1.0, ref.u.cwiseAbs().maxCoeff());
      const double plan_err = (ws.U - ref.u).cwiseAbs().maxCoeff() / u_scale;
      const bool ok =
          missing.empty() && loose.empty() && std::isfinite(plan_err) && plan_err <= tol.plan;
      std::string detail = "block " + std::to_string(b) + ": plan differs from Ipopt's by " +
                           fmt(plan_err) + " (relative)";
      if (!missing.empty())
        detail += "; rows active at Ipopt's optimum but not in the set: " + row_list(missing);
      if (!loose.empty()) detail += "; rows of the set not tight there: " + row_list(loose);
      const double score = ok ? plan_err / tol.plan : HUGE_VAL;
      tally.add(ok, score, offender(db, t, e, plan_err, tol.plan, detail));
    }
  }
}

}  // namespace epc::compiler::detail
