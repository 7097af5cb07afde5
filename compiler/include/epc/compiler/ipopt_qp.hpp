#pragma once
// Independent reference for the runtime QP solvers: the same QP solved by Ipopt's interior-point
// method, which shares no code or algorithm with the dual active-set solver. Used by the tests
// and by validation of compiled databases.
#include <string>

#include "epc/types.hpp"

namespace epc::compiler {

struct IpoptQpResult {
  bool converged = false;  ///< Ipopt reported Solve_Succeeded at the requested tolerance
  Vec u;                   ///< n, primal solution (Ipopt's last iterate if not converged)
  Vec lambda;              ///< m, multipliers of Gamma U <= gamma, >= 0 (same sign as the runtime)
  double objective = 0;    ///< 1/2 u'Hu + h'u
  int iterations = 0;      ///< Ipopt iterations
  std::string message;     ///< Ipopt's return status in words, or the reason it did not run
};

/// Solves  min 1/2 U'HU + h'U  s.t. Gamma U <= gamma  with Ipopt (interior point, MUMPS), exact
/// constant Hessian (symmetric part of H) and constant Jacobian. H: n x n, h: n, Gamma: m x n,
/// gamma: m. tol is Ipopt's `tol` (scaled KKT error); bounds are not relaxed
/// (bound_relax_factor 0) so that the result can be compared to an exact active-set solution.
/// Wrong sizes or non-finite data give converged = false with a message. Prints nothing.
/// Allocates; offline only.
IpoptQpResult solve_qp_ipopt(const Mat& H, const Vec& h, const Mat& Gamma, const Vec& gamma,
                             double tol = 1e-12);

}  // namespace epc::compiler
