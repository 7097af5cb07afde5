#include "epc/mpc/problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <sstream>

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
  if (!(dt > 0.0) || !std::isfinite(dt)) return "dt: expected a positive finite prediction step";
  if (A.rows() != nx || A.cols() != nx || !all_finite(A)) {
    os << "A: expected a finite " << nx << "x" << nx << " matrix";
    return os.str();
  }
  if (B.rows() != nx || B.cols() != nu || !all_finite(B)) {
    os << "B: expected a finite " << nx << "x" << nu << " matrix";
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
  return {};
}

}  // namespace epc
