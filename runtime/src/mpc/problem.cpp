#include "epc/mpc/problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <sstream>

#include "epc/mpc/limits.hpp"
#include "epc/qp/dual_active_set.hpp"

namespace epc {
namespace {

void append_row(Mat& G, Vec& g, const Vec& a, double b) {
  const Index rows = G.rows();
  G.conservativeResize(rows + 1, G.cols());
  G.row(rows) = a.transpose();
  g.conservativeResize(rows + 1);
  g(rows) = b;
}

bool all_finite(const Mat& m) {
  return m.allFinite();
}

std::string check_weight(const Mat& W, Index dim, const char* name, int k, bool positive_definite) {
  std::ostringstream os;
  if (W.rows() != dim || W.cols() != dim) {
    os << name << "[" << k << "]: expected " << dim << "x" << dim << ", got " << W.rows() << "x"
       << W.cols();
    return os.str();
  }
  if (!all_finite(W)) {
    os << name << "[" << k << "]: non-finite entry";
    return os.str();
  }
  if (!W.isApprox(W.transpose(), 1e-12) && (W - W.transpose()).norm() > 1e-12) {
    os << name << "[" << k << "]: not symmetric";
    return os.str();
  }
  Eigen::SelfAdjointEigenSolver<Mat> es(W, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues().minCoeff();
  const double scale = std::max(1.0, es.eigenvalues().cwiseAbs().maxCoeff());
  if (positive_definite ? !(lmin > 1e-12 * scale) : !(lmin >= -1e-12 * scale)) {
    os << name << "[" << k << "]: expected symmetric positive "
       << (positive_definite ? "definite" : "semidefinite") << ", smallest eigenvalue " << lmin;
    return os.str();
  }
  return {};
}

// The metadata of row i of G (x_{step} for state rows, u_{step} for input rows) against the
// row itself. `row` numbers the row in the stacked order of the artifact (state rows of every
// step, then input rows) so that a message points at the element of row_side, row_step,
// row_box_index and row_box_sign. A box row must be exactly box_sign * e_box_index: the
// runtime reads its bound as the variable's bound (input clip, safe input, robust margins).
std::string check_row(const ConstraintRow& r, ConstraintSide side, int step, const Mat& G, Index i,
                      int row) {
  const Index dim = G.cols();
  const char* what = side == ConstraintSide::kState ? "x_" : "u_";
  std::ostringstream os;
  if (r.side != side) {
    os << "row_side: row " << row << " is " << static_cast<int>(r.side) << ", expected "
       << static_cast<int>(side)
       << (side == ConstraintSide::kState ? " (a state row)" : " (an input row)");
  } else if (r.step != step) {
    os << "row_step: row " << row << " is " << r.step << ", expected " << step
       << " (the step of the rows it belongs to)";
  } else if (r.box_index < -1 || r.box_index >= dim) {
    os << "row_box_index: row " << row << " is " << r.box_index
       << ", expected -1 or a variable in [0, " << dim << ")";
  } else if (r.box_sign < -1 || r.box_sign > 1 || (r.box_sign == 0) != (r.box_index == -1)) {
    os << "row_box_sign: row " << row << " is " << r.box_sign
       << ", expected +1 or -1 for a box row and 0 exactly when box_index is -1";
  } else if (r.box_index >= 0) {
    const Vec expected = r.box_sign * Vec::Unit(dim, r.box_index);
    if (G.row(i).transpose() != expected) {
      // Name the metadata that the stored coefficients contradict.
      const bool sign_only = G.row(i).transpose() == -expected;
      os << (sign_only ? "row_box_sign: row " : "row_box_index: row ") << row << " says "
         << (r.box_sign > 0 ? "+" : "-") << "e_" << r.box_index << " (a box row of " << what << step
         << "[" << r.box_index << "]), but its coefficients are not "
         << (sign_only ? "of that sign" : "that unit vector")
         << "; expected box metadata equal to the row, or -1/0 for a general row";
    }
  }
  return os.str();
}

// Whether {z : G z <= g} is non-empty: the dual active-set method on min 1/2 |z|^2 subject to
// the rows either finds the minimum-norm point or proves the rows inconsistent.
bool nonempty(const Mat& G, const Vec& g) {
  if (G.rows() == 0) return true;
  const auto n = static_cast<int>(G.cols()), m = static_cast<int>(G.rows());
  QpSettings settings;
  settings.max_iterations = 10 * (n + m);
  DualActiveSetQp qp(n, m, settings);
  if (!qp.setup(Mat::Identity(n, n), G)) return false;
  return qp.solve(Vec::Zero(n), g) == QpStatus::kOptimal;
}

}  // namespace

MpcProblem MpcProblem::create(const Mat& A_, const Mat& B_, int N_, double dt_) {
  MpcProblem p;
  p.nx = static_cast<int>(A_.rows());
  p.nu = static_cast<int>(B_.cols());
  p.N = N_;
  p.dt = dt_;
  p.A = A_;
  p.B = B_;
  const int n = N_ > 0 ? N_ : 0;
  p.Q.assign(n, Mat::Zero(p.nx, p.nx));
  p.R.assign(n, Mat::Zero(p.nu, p.nu));
  p.Gx.assign(n, Mat::Zero(0, p.nx));
  p.Gu.assign(n, Mat::Zero(0, p.nu));
  p.gx.assign(n, Vec::Zero(0));
  p.gu.assign(n, Vec::Zero(0));
  p.state_rows.assign(n, {});
  p.input_rows.assign(n, {});
  return p;
}

void MpcProblem::set_weights(const Mat& Qk, const Mat& Rk) {
  for (int k = 0; k < N; ++k) {
    Q[k] = Qk;
    R[k] = Rk;
  }
}

void MpcProblem::add_state_box(int index, double lower, double upper) {
  for (int k = 0; k < N; ++k) {
    const Vec e = Vec::Unit(nx, index);
    if (std::isfinite(upper)) {
      append_row(Gx[k], gx[k], e, upper);
      state_rows[k].push_back({ConstraintSide::kState, k + 1, index, +1});
    }
    if (std::isfinite(lower)) {
      append_row(Gx[k], gx[k], -e, -lower);
      state_rows[k].push_back({ConstraintSide::kState, k + 1, index, -1});
    }
  }
}

void MpcProblem::add_input_box(int index, double lower, double upper) {
  for (int k = 0; k < N; ++k) {
    const Vec e = Vec::Unit(nu, index);
    if (std::isfinite(upper)) {
      append_row(Gu[k], gu[k], e, upper);
      input_rows[k].push_back({ConstraintSide::kInput, k, index, +1});
    }
    if (std::isfinite(lower)) {
      append_row(Gu[k], gu[k], -e, -lower);
      input_rows[k].push_back({ConstraintSide::kInput, k, index, -1});
    }
  }
}

void MpcProblem::add_state_row(int step, const Vec& a, double b) {
  append_row(Gx[step - 1], gx[step - 1], a, b);
  state_rows[step - 1].push_back({ConstraintSide::kState, step, -1, 0});
}

void MpcProblem::add_input_row(int step, const Vec& a, double b) {
  append_row(Gu[step], gu[step], a, b);
  input_rows[step].push_back({ConstraintSide::kInput, step, -1, 0});
}

int MpcProblem::state_constraint_count() const {
  int m = 0;
  for (const Mat& G : Gx) m += static_cast<int>(G.rows());
  return m;
}

int MpcProblem::input_constraint_count() const {
  int m = 0;
  for (const Mat& G : Gu) m += static_cast<int>(G.rows());
  return m;
}

Vec MpcProblem::stacked_gx() const {
  Vec out(state_constraint_count());
  Index o = 0;
  for (const Vec& g : gx) {
    out.segment(o, g.size()) = g;
    o += g.size();
  }
  return out;
}

Vec MpcProblem::stacked_gu() const {
  Vec out(input_constraint_count());
  Index o = 0;
  for (const Vec& g : gu) {
    out.segment(o, g.size()) = g;
    o += g.size();
  }
  return out;
}

void MpcProblem::deviation_state_bounds(ConstVecRef x_nom, VecRef gx_out) const {
  Index o = 0;
  for (int k = 0; k < N; ++k) {
    const Index rk = Gx[k].rows();
    gx_out.segment(o, rk) = gx[k];
    gx_out.segment(o, rk).noalias() -= Gx[k] * x_nom;
    o += rk;
  }
}

std::string MpcProblem::validate() const {
  std::ostringstream os;
  if (nx <= 0 || nu <= 0) return "nx, nu: expected positive dimensions";
  if (N <= 0) return "horizon: expected a positive integer";
  if (!(dt >= kMinPredictionStep && dt <= kMaxPredictionStep)) {
    os << "dt: " << dt << " s, expected a prediction step in [" << kMinPredictionStep << ", "
       << kMaxPredictionStep << "] s";
    return os.str();
  }
  if (A.rows() != nx || A.cols() != nx || !all_finite(A)) {
    os << "A: expected a finite " << nx << "x" << nx << " matrix";
    return os.str();
  }
  // A zero-order-hold A = e^{Ac dt} is never singular; one with an exactly zero pivot is no
  // discretization (a stable mode at a long dt may be tiny, so only zero counts).
  Eigen::FullPivLU<Mat> lu(A);
  lu.setThreshold(std::numeric_limits<double>::min());
  if (lu.rank() < nx) {
    os << "A: singular " << nx << "x" << nx
       << " matrix, expected a discretized state matrix e^{Ac dt} (invertible)";
    return os.str();
  }
  if (B.rows() != nx || B.cols() != nu || !all_finite(B)) {
    os << "B: expected a finite " << nx << "x" << nu << " matrix";
    return os.str();
  }
  if (B.isZero(0.0)) {
    os << "B: all zero, expected an input matrix through which the inputs act";
    return os.str();
  }
  const auto n = static_cast<std::size_t>(N);
  if (Q.size() != n || R.size() != n || Gx.size() != n || Gu.size() != n || gx.size() != n ||
      gu.size() != n || state_rows.size() != n || input_rows.size() != n) {
    os << "Q, R, Gx, Gu, gx, gu: expected " << N << " per-step entries";
    return os.str();
  }
  for (int k = 0; k < N; ++k) {
    std::string e = check_weight(Q[k], nx, "Q", k + 1, false);
    if (!e.empty()) return e;
    e = check_weight(R[k], nu, "R", k, true);
    if (!e.empty()) return e;
    if (Gx[k].cols() != nx || gx[k].size() != Gx[k].rows() || !all_finite(Gx[k]) ||
        static_cast<Index>(state_rows[k].size()) != Gx[k].rows()) {
      os << "Gx[" << k + 1 << "]: expected rows x " << nx << " with one finite bound per row";
      return os.str();
    }
    if (Gu[k].cols() != nu || gu[k].size() != Gu[k].rows() || !all_finite(Gu[k]) ||
        static_cast<Index>(input_rows[k].size()) != Gu[k].rows()) {
      os << "Gu[" << k << "]: expected rows x " << nu << " with one finite bound per row";
      return os.str();
    }
    // Bounds may be +inf-free only: an infinite bound is expressed by omitting the row.
    if (!gx[k].allFinite() || !gu[k].allFinite()) {
      os << "gx/gu at step " << k << ": expected finite bounds (omit a row instead of inf)";
      return os.str();
    }
  }
  int row = 0;
  for (int side = 0; side < 2; ++side)
    for (int k = 0; k < N; ++k) {
      const bool state = side == 0;
      const auto ks = static_cast<std::size_t>(k);
      const std::vector<ConstraintRow>& rows = state ? state_rows[ks] : input_rows[ks];
      for (std::size_t i = 0; i < rows.size(); ++i, ++row) {
        std::string e = state ? check_row(rows[i], ConstraintSide::kState, k + 1, Gx[ks],
                                          static_cast<Index>(i), row)
                              : check_row(rows[i], ConstraintSide::kInput, k, Gu[ks],
                                          static_cast<Index>(i), row);
        if (!e.empty()) return e;
      }
    }
  // Nominal bounds that no state or input satisfies make every tick infeasible: the database
  // never answers and the fallback only trades violations.
  for (int k = 0; k < N; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    if (!nonempty(Gx[ks], gx[ks])) {
      os << "gx[" << k + 1 << "]: no state x_" << k + 1 << " satisfies the " << Gx[ks].rows()
         << " state rows of step " << k + 1 << ", expected feasible nominal bounds";
      return os.str();
    }
    if (!nonempty(Gu[ks], gu[ks])) {
      os << "gu[" << k << "]: no input u_" << k << " satisfies the " << Gu[ks].rows()
         << " input rows of step " << k << ", expected feasible nominal bounds";
      return os.str();
    }
  }
  return {};
}

}  // namespace epc
