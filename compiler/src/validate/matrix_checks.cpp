// Checks on the fixed matrices: H of the condensed problem and of every block, the cached
// M_a of every entry, and the linear independence of every stored active set.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <string>

#include "epc/control/affine_law.hpp"
#include "validate/checks.hpp"

namespace epc::compiler::detail {
namespace {

// Symmetry and definiteness of one Hessian; the score is how close either comes to its limit.
void one_hessian(const Database& db, const Mat& H, const std::string& what,
                 const ValidationTolerances& tol, Tally& tally) {
  const double scale = std::max(H.cwiseAbs().maxCoeff(), 1e-300);
  const double asym = (H - H.transpose()).cwiseAbs().maxCoeff() / scale;
  const Eigen::SelfAdjointEigenSolver<Mat> eig(0.5 * (H + H.transpose()), Eigen::EigenvaluesOnly);
  double ratio = -1;
  if (eig.info() == Eigen::Success && eig.eigenvalues().size() > 0)
    ratio = eig.eigenvalues().minCoeff() / std::max(eig.eigenvalues().maxCoeff(), 1e-300);
  const bool ok = std::isfinite(asym) && asym <= tol.symmetry && ratio > tol.definiteness;
  // Both tests as one score: the larger of the two fractions of the allowed margin used.
  const double score = std::max(asym / tol.symmetry, tol.definiteness / std::max(ratio, 1e-300));
  tally.add(ok, score,
            offender(db, -1, -1, ratio, tol.definiteness,
                     what + ": lambda_min/lambda_max " + fmt(ratio) + ", asymmetry " + fmt(asym)));
}

}  // namespace

void check_hessian(const Database& db, const ValidationTolerances& tol, Tally& tally) {
  one_hessian(db, db.mpc().H(), "condensed H", tol, tally);
  for (int b = 0; b < static_cast<int>(db.blocks().blocks.size()); ++b)
    one_hessian(db, db.block_qp(b).H(), "H of block " + std::to_string(b), tol, tally);
}

void check_cached_matrices(const Database& db, const ValidationTolerances& tol, Tally& tally) {
  const auto& tables = db.data().tables;
  for (int t = 0; t < static_cast<int>(tables.size()); ++t) {
    const ParametricQp& qp =
        db.block_qp(db.blocks().tables[static_cast<std::size_t>(t)].representative);
    const ControllerTableData& tb = tables[static_cast<std::size_t>(t)];
    for (long e = 0; e < tb.entries(); ++e) {
      const std::vector<int> rows = entry_rows(tb, e);
      const auto na = static_cast<Index>(rows.size());
      const Eigen::Map<const Mat> stored(
          tb.matrices.data() + tb.matrix_offsets[static_cast<std::size_t>(e)], na, na);
      CompactLaw law;
      if (!law.build(qp, rows)) {
        tally.fail(offender(db, t, e, HUGE_VAL, tol.cached_matrix,
                            "M_a cannot be recomputed: Gamma_a H^-1 Gamma_a' is singular"));
        continue;
      }
      if (na == 0) {
        tally.add(true, -1, offender(db, t, e, 0, tol.cached_matrix, "empty active set"));
        continue;
      }
      Index i = 0, j = 0;
      const double err = (stored - law.M()).cwiseAbs().maxCoeff(&i, &j);
      const double rel = err / std::max(law.M().cwiseAbs().maxCoeff(), 1e-300);
      const bool ok = std::isfinite(rel) && rel <= tol.cached_matrix;
      tally.add(ok, rel,
                offender(db, t, e, rel, tol.cached_matrix,
                         "M_a(" + std::to_string(i) + "," + std::to_string(j) + ") stored " +
                             fmt(stored(i, j)) + ", recomputed " + fmt(law.M()(i, j)) +
                             " (relative difference)"));
    }
  }
}

void check_independence(const Database& db, const ValidationTolerances& tol, Tally& tally) {
  const auto& tables = db.data().tables;
  for (int t = 0; t < static_cast<int>(tables.size()); ++t) {
    const ParametricQp& qp =
        db.block_qp(db.blocks().tables[static_cast<std::size_t>(t)].representative);
    // In the H^-1 metric, as the QP solver judges dependence: columns L^-1 Gamma_i'.
    const Eigen::LLT<Mat> llt(qp.H());
    const ControllerTableData& tb = tables[static_cast<std::size_t>(t)];
    for (long e = 0; e < tb.entries(); ++e) {
      const std::vector<int> rows = entry_rows(tb, e);
      if (rows.empty()) {
        tally.add(true, 0, offender(db, t, e, 1, tol.independence, "empty active set"));
        continue;
      }
      Mat Y(qp.n(), static_cast<Index>(rows.size()));
      for (std::size_t k = 0; k < rows.size(); ++k)
        Y.col(static_cast<Index>(k)) = qp.Gamma().row(rows[k]).transpose();
      llt.matrixL().solveInPlace(Y);
      for (Index k = 0; k < Y.cols(); ++k) {
        const double nrm = Y.col(k).norm();
        if (nrm > 0) Y.col(k) /= nrm;
      }
      const Eigen::JacobiSVD<Mat> svd(Y);
      const double smin = svd.singularValues().size() ? svd.singularValues().minCoeff() : 0.0;
      const bool ok = std::isfinite(smin) && smin >= tol.independence && Y.cols() <= Y.rows();
      tally.add(ok, tol.independence / std::max(smin, 1e-300),
                offender(db, t, e, smin, tol.independence,
                         std::to_string(rows.size()) +
                             " active rows: smallest singular value of the normalized "
                             "L^-1 Gamma_a'"));
    }
  }
}

}  // namespace epc::compiler::detail
