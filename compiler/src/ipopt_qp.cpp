#include "epc/compiler/ipopt_qp.hpp"

#include "ipopt_status.hpp"

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>
#include <exception>
#include <vector>

namespace epc::compiler {
namespace {

using Ipopt::Index;
using Ipopt::Number;

// Ipopt treats bounds beyond +-1e19 as absent.
constexpr Number kNoBound = 2e19;

// The QP as an Ipopt TNLP. Structural zeros of Gamma and H are left out of the sparsity
// patterns: MUMPS then factors the real structure (MPC rows are mostly sparse).
class QpNlp : public Ipopt::TNLP {
 public:
  QpNlp(const Mat& H, const Vec& h, const Mat& Gamma, const Vec& gamma, IpoptQpResult& out)
      : hs_(0.5 * (H + H.transpose())), h_(h), gamma_mat_(Gamma), gamma_(gamma), out_(out) {
    const Index n = static_cast<Index>(h.size());
    for (Index i = 0; i < static_cast<Index>(Gamma.rows()); ++i)
      for (Index j = 0; j < n; ++j)
        if (Gamma(i, j) != 0.0) jac_.push_back({i, j});
    for (Index i = 0; i < n; ++i)
      for (Index j = 0; j <= i; ++j)
        if (hs_(i, j) != 0.0) hess_.push_back({i, j});
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = static_cast<Index>(h_.size());
    m = static_cast<Index>(gamma_.size());
    nnz_jac_g = static_cast<Index>(jac_.size());
    nnz_h_lag = static_cast<Index>(hess_.size());
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = -kNoBound;
      x_u[i] = kNoBound;
    }
    for (Index i = 0; i < m; ++i) {
      g_l[i] = -kNoBound;
      g_u[i] = gamma_[i];
    }
    return true;
  }

  bool get_constraints_linearity(Index m, LinearityType* types) override {
    for (Index i = 0; i < m; ++i) types[i] = Ipopt::TNLP::LINEAR;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool, Number*, Number*, Index, bool,
                          Number*) override {
    if (init_x)
      for (Index i = 0; i < n; ++i) x[i] = 0.0;
    return true;
  }

  bool eval_f(Index n, const Number* x, bool, Number& f) override {
    const Eigen::Map<const Vec> xv(x, n);
    f = 0.5 * xv.dot(hs_ * xv) + h_.dot(xv);
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad) override {
    Eigen::Map<Vec>(grad, n) = hs_ * Eigen::Map<const Vec>(x, n) + h_;
    return true;
  }

  bool eval_g(Index n, const Number* x, bool, Index m, Number* g) override {
    Eigen::Map<Vec>(g, m) = gamma_mat_ * Eigen::Map<const Vec>(x, n);
    return true;
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index nele, Index* rows, Index* cols,
                  Number* values) override {
    if (values == nullptr) {
      for (Index k = 0; k < nele; ++k) {
        rows[k] = jac_[k].first;
        cols[k] = jac_[k].second;
      }
    } else {
      for (Index k = 0; k < nele; ++k) values[k] = gamma_mat_(jac_[k].first, jac_[k].second);
    }
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele,
              Index* rows, Index* cols, Number* values) override {
    if (values == nullptr) {
      for (Index k = 0; k < nele; ++k) {
        rows[k] = hess_[k].first;
        cols[k] = hess_[k].second;
      }
    } else {
      for (Index k = 0; k < nele; ++k)
        values[k] = obj_factor * hs_(hess_[k].first, hess_[k].second);
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*,
                         const Number*, Index m, const Number*, const Number* lambda,
                         Number obj_value, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    out_.u = Eigen::Map<const Vec>(x, n);
    // Ipopt's Lagrangian is f + lambda'g, so an active upper bound g <= gamma has lambda >= 0,
    // the same convention as the runtime solver.
    out_.lambda = Eigen::Map<const Vec>(lambda, m);
    out_.objective = obj_value;
  }

 private:
  Mat hs_;
  Vec h_;
  Mat gamma_mat_;
  Vec gamma_;
  IpoptQpResult& out_;
  std::vector<std::pair<Index, Index>> jac_;
  std::vector<std::pair<Index, Index>> hess_;
};

}  // namespace

const char* ipopt_status_text(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return "solve succeeded";
    case Ipopt::Solved_To_Acceptable_Level:
      return "solved to acceptable level only";
    case Ipopt::Infeasible_Problem_Detected:
      return "infeasible problem detected";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "search direction became too small";
    case Ipopt::Diverging_Iterates:
      return "diverging iterates";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "maximum iterations exceeded";
    case Ipopt::Restoration_Failed:
      return "restoration failed";
    case Ipopt::Error_In_Step_Computation:
      return "error in step computation";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "not enough degrees of freedom";
    case Ipopt::Invalid_Problem_Definition:
      return "invalid problem definition";
    case Ipopt::Invalid_Option:
      return "invalid option";
    case Ipopt::Invalid_Number_Detected:
      return "invalid number detected";
    default:
      return "ipopt failed";
  }
}

IpoptQpResult solve_qp_ipopt(const Mat& H, const Vec& h, const Mat& Gamma, const Vec& gamma,
                             double tol) {
  IpoptQpResult result;
  const Index n = static_cast<Index>(h.size());
  if (H.rows() != n || H.cols() != n || Gamma.cols() != n || Gamma.rows() != gamma.size()) {
    result.message = "size mismatch";
    return result;
  }
  if (!H.allFinite() || !h.allFinite() || !Gamma.allFinite() || !gamma.allFinite()) {
    result.message = "non-finite data";
    return result;
  }
  result.u = Vec::Zero(n);
  result.lambda = Vec::Zero(gamma.size());

  try {
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    Ipopt::OptionsList& opt = *app->Options();
    opt.SetIntegerValue("print_level", 0);
    opt.SetStringValue("sb", "yes");
    opt.SetNumericValue("tol", tol);
    // Only the true optimum is of use to a reference: no "acceptable" early stop.
    opt.SetIntegerValue("acceptable_iter", 0);
    opt.SetIntegerValue("max_iter", 3000);
    opt.SetNumericValue("bound_relax_factor", 0.0);
    opt.SetStringValue("mu_strategy", "adaptive");
    opt.SetStringValue("hessian_constant", "yes");
    opt.SetStringValue("jac_c_constant", "yes");
    opt.SetStringValue("jac_d_constant", "yes");
    if (app->Initialize("") != Ipopt::Solve_Succeeded) {
      result.message = "ipopt initialization failed";
      return result;
    }
    Ipopt::SmartPtr<Ipopt::TNLP> nlp = new QpNlp(H, h, Gamma, gamma, result);
    const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(nlp);
    result.converged = status == Ipopt::Solve_Succeeded;
    result.message = ipopt_status_text(status);
    if (Ipopt::IsValid(app->Statistics()))
      result.iterations = static_cast<int>(app->Statistics()->IterationCount());
  } catch (const std::exception& e) {
    result.converged = false;
    result.message = std::string("ipopt threw: ") + e.what();
  } catch (...) {
    result.converged = false;
    result.message = "ipopt threw a non-standard exception";
  }
  // Recomputed here: Ipopt's reported value is of its scaled problem.
  const Mat hs = 0.5 * (H + H.transpose());
  result.objective = 0.5 * result.u.dot(hs * result.u) + h.dot(result.u);
  return result;
}

}  // namespace epc::compiler
