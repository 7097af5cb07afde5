#include "epc/compiler/tune/gain_fit.hpp"

#include "../ipopt_status.hpp"

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>

namespace epc::compiler {

LqrGains lqr_of_weights(const Mat& A, const Mat& B, int N, const DiagonalWeights& w) {
  if (N < 1) {
    LqrGains out;
    out.error = "horizon: expected N >= 1, got " + std::to_string(N);
    return out;
  }
  const Vec& terminal = w.terminal.size() > 0 ? w.terminal : w.state;
  return finite_horizon_lqr(A, B, w.state.asDiagonal().toDenseMatrix(),
                            w.input.asDiagonal().toDenseMatrix(),
                            terminal.asDiagonal().toDenseMatrix(), N);
}

PdFeedback pd_state_feedback(const Mat& A, const Mat& B, double dt, const Vec& kp, const Vec& kd) {
  PdFeedback out;
  const Index nx = A.rows();
  const Index nu = B.cols();
  if (A.cols() != nx || B.rows() != nx || nu == 0 || nx != 2 * nu) {
    out.error =
        "the model is not a chain of double integrators per input (nx = " + std::to_string(nx) +
        ", nu = " + std::to_string(nu) + "; a PD law per axis needs nx = 2 nu, state [q; qdot])";
    return out;
  }
  if (!(dt > 0.0) || !std::isfinite(dt)) {
    out.error = "dt: expected a positive prediction step";
    return out;
  }
  if (kp.size() != nu || kd.size() != nu || !kp.allFinite() || !kd.allFinite()) {
    out.error = "kp, kd: expected " + std::to_string(nu) + " finite gains each (one per axis)";
    return out;
  }
  // The exact ZOH of q'' = G u: A = [I dt I; 0 I], B = [dt^2/2 G; dt G].
  Mat expected = Mat::Identity(nx, nx);
  expected.topRightCorner(nu, nu) = dt * Mat::Identity(nu, nu);
  const double tol = 1e-9;
  if ((A - expected).cwiseAbs().maxCoeff() > tol * std::max(1.0, dt)) {
    out.error =
        "the model is not a chain of double integrators per input: A is not [I dt*I; 0 I] "
        "(state [q; qdot] with q' = qdot)";
    return out;
  }
  const Mat lower = B.bottomRows(nu);
  const double bmax = std::max(B.cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
  if ((B.topRows(nu) - 0.5 * dt * lower).cwiseAbs().maxCoeff() > tol * bmax) {
    out.error =
        "the model is not a chain of double integrators per input: B is not [dt^2/2 G; dt G] "
        "(the input must act on qdot' only)";
    return out;
  }
  const Mat G = lower / dt;
  const Eigen::FullPivLU<Mat> lu(G);
  if (lu.rank() < nu) {
    out.error = "the input does not reach every axis (G = d qddot / du is singular)";
    return out;
  }
  out.input_map = lu.inverse();
  Mat pd(nu, nx);
  pd << kp.asDiagonal().toDenseMatrix(), kd.asDiagonal().toDenseMatrix();
  out.K = -out.input_map * pd;
  return out;
}

PdFeedback pd_state_feedback(const MpcProblem& problem, const Vec& kp, const Vec& kd) {
  return pd_state_feedback(problem.A, problem.B, problem.dt, kp, kd);
}

namespace {

// Disjoint sets over the states (0..nx-1) and inputs (nx..nx+nu-1).
struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(static_cast<std::size_t>(n)) {
    std::iota(parent.begin(), parent.end(), 0);
  }
  int find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(int a, int b) { parent[find(a)] = find(b); }
};

double pseudo_huber(double d, double eps) {
  return std::sqrt(d * d + eps * eps) - eps;
}

}  // namespace

GainFitObjective::GainFitObjective(const Mat& A, const Mat& B, int N, const Mat& K_des,
                                   const DiagonalWeights& initial, const GainFitOptions& options)
    : A_(A), B_(B), K_des_(K_des), N_(N), initial_(initial) {
  const Index nx = A.rows();
  const Index nu = B.cols();
  auto fail = [&](const std::string& message) {
    error_ = message;
    vars_.clear();
    normalisation_.clear();
  };
  if (A.cols() != nx || B.rows() != nx || nx == 0 || nu == 0) {
    fail("A, B: expected A nx x nx and B nx x nu with nx, nu >= 1");
    return;
  }
  if (!A.allFinite() || !B.allFinite()) {
    fail("A, B: expected finite entries");
    return;
  }
  if (N < 1) {
    fail("horizon: expected N >= 1, got " + std::to_string(N));
    return;
  }
  if (K_des.rows() != nu || K_des.cols() != nx || !K_des.allFinite()) {
    fail("K_des: expected a finite nu x nx (" + std::to_string(nu) + " x " + std::to_string(nx) +
         ") matrix");
    return;
  }
  if (initial.state.size() != nx || !initial.state.allFinite() ||
      (initial.state.array() < 0).any()) {
    fail("initial state weights: expected " + std::to_string(nx) + " finite non-negative values");
    return;
  }
  if (initial.input.size() != nu || !initial.input.allFinite() ||
      !(initial.input.array() > 0).all()) {
    fail("initial input weights: expected " + std::to_string(nu) + " positive values");
    return;
  }
  const bool has_terminal = initial.terminal.size() > 0;
  if (has_terminal && (initial.terminal.size() != nx || !initial.terminal.allFinite() ||
                       (initial.terminal.array() < 0).any())) {
    fail("initial terminal weights: expected none or " + std::to_string(nx) +
         " finite non-negative values");
    return;
  }
  if (!(options.weight_range > 1) || !std::isfinite(options.weight_range)) {
    fail("weight_range: expected a finite number > 1");
    return;
  }
  if (!(options.eps_relative > 0) || !std::isfinite(options.eps_relative)) {
    fail("eps_relative: expected a positive number");
    return;
  }
  if (options.mask.size() == 0) {
    mask_ = Mat::Ones(nu, nx);
  } else {
    if (options.mask.rows() != nu || options.mask.cols() != nx ||
        !(options.mask.array() == 0.0 || options.mask.array() == 1.0).all()) {
      fail("mask: expected a nu x nx matrix of 0 and 1");
      return;
    }
    mask_ = options.mask;
  }
  if (!options.free_state.empty() && static_cast<Index>(options.free_state.size()) != nx) {
    fail("free_state: expected none or " + std::to_string(nx) + " flags");
    return;
  }
  if (!options.free_input.empty() && static_cast<Index>(options.free_input.size()) != nu) {
    fail("free_input: expected none or " + std::to_string(nu) + " flags");
    return;
  }
  auto state_free = [&](Index i) {
    return options.free_state.empty() || options.free_state[static_cast<std::size_t>(i)];
  };
  auto input_free = [&](Index j) {
    return options.free_input.empty() || options.free_input[static_cast<std::size_t>(j)];
  };

  const double kmax = K_des.cwiseProduct(mask_).cwiseAbs().maxCoeff();
  scale_ = kmax > 0 ? kmax : 1.0;
  eps_ = options.eps_relative * scale_;

  // Decoupled subsystems: states and inputs linked by a structural nonzero of A or B. Entries
  // below 1e-12 of the largest are rounding of the discretization, not couplings; treating a
  // real but tiny coupling as absent only fixes one weight more than needed.
  UnionFind uf(static_cast<int>(nx + nu));
  const double atol = 1e-12 * A.cwiseAbs().maxCoeff();
  const double btol = 1e-12 * B.cwiseAbs().maxCoeff();
  for (Index i = 0; i < nx; ++i) {
    for (Index k = 0; k < nx; ++k)
      if (std::abs(A(i, k)) > atol) uf.join(static_cast<int>(i), static_cast<int>(k));
    for (Index j = 0; j < nu; ++j)
      if (std::abs(B(i, j)) > btol) uf.join(static_cast<int>(i), static_cast<int>(nx + j));
  }

  std::vector<bool> fix_state(static_cast<std::size_t>(nx)),
      fix_input(static_cast<std::size_t>(nu));
  std::vector<double> ref(static_cast<std::size_t>(nx + nu), 1.0);  // by component root
  for (int root = 0; root < static_cast<int>(nx + nu); ++root) {
    if (uf.find(root) != root) continue;
    std::vector<Index> states, inputs;
    for (Index i = 0; i < nx; ++i)
      if (uf.find(static_cast<int>(i)) == root) states.push_back(i);
    for (Index j = 0; j < nu; ++j)
      if (uf.find(static_cast<int>(nx + j)) == root) inputs.push_back(j);
    bool in_cost = false;
    for (Index j : inputs) in_cost = in_cost || mask_.row(j).any();
    if (!in_cost) {
      // No input, or none of its gains is fitted: its weights cannot change the fitted entries.
      for (Index i : states) fix_state[static_cast<std::size_t>(i)] = true;
      for (Index j : inputs) fix_input[static_cast<std::size_t>(j)] = true;
      continue;
    }
    double anchor = 0.0;  // a positive weight the caller already holds fixed
    for (Index i : states)
      if (!state_free(i)) {
        fix_state[static_cast<std::size_t>(i)] = true;
        if (anchor == 0.0 && initial.state(i) > 0) anchor = initial.state(i);
      }
    for (Index j : inputs)
      if (!input_free(j)) {
        fix_input[static_cast<std::size_t>(j)] = true;
        if (anchor == 0.0) anchor = initial.input(j);
      }
    if (anchor == 0.0) {
      // The scale of this subsystem is free: fix its first input weight (in_cost: one exists).
      const Index j = inputs.front();
      fix_input[static_cast<std::size_t>(j)] = true;
      anchor = initial.input(j);
      normalisation_.push_back({FitVariable::Kind::kInput, static_cast<int>(j)});
    }
    ref[static_cast<std::size_t>(root)] = anchor;
  }

  // Only ratios to the subsystem's normalising weight matter, so the box is about it; a start
  // outside the box is moved onto it.
  const double span = std::log(options.weight_range);
  std::vector<double> z0, lo, hi;
  auto add = [&](FitVariable::Kind kind, Index index, double value, int node) {
    const double r = std::log(ref[static_cast<std::size_t>(uf.find(node))]);
    vars_.push_back({kind, static_cast<int>(index)});
    lo.push_back(r - span);
    hi.push_back(r + span);
    z0.push_back(std::clamp(value > 0 ? std::log(value) : r, r - span, r + span));
  };
  for (Index i = 0; i < nx; ++i)
    if (!fix_state[static_cast<std::size_t>(i)])
      add(FitVariable::Kind::kState, i, initial.state(i), static_cast<int>(i));
  if (has_terminal)
    for (Index i = 0; i < nx; ++i)
      if (!fix_state[static_cast<std::size_t>(i)])
        add(FitVariable::Kind::kTerminal, i, initial.terminal(i), static_cast<int>(i));
  for (Index j = 0; j < nu; ++j)
    if (!fix_input[static_cast<std::size_t>(j)])
      add(FitVariable::Kind::kInput, j, initial.input(j), static_cast<int>(nx + j));
  const auto n = static_cast<Index>(z0.size());
  z0_ = Eigen::Map<const Vec>(z0.data(), n);
  lower_ = Eigen::Map<const Vec>(lo.data(), n);
  upper_ = Eigen::Map<const Vec>(hi.data(), n);
}

DiagonalWeights GainFitObjective::weights(const Vec& z) const {
  DiagonalWeights w = initial_;
  for (std::size_t j = 0; j < vars_.size(); ++j) {
    const double v = std::exp(z(static_cast<Index>(j)));
    const FitVariable& var = vars_[j];
    if (var.kind == FitVariable::Kind::kState) w.state(var.index) = v;
    if (var.kind == FitVariable::Kind::kTerminal) w.terminal(var.index) = v;
    if (var.kind == FitVariable::Kind::kInput) w.input(var.index) = v;
  }
  return w;
}

Mat GainFitObjective::gain(const Vec& z, std::vector<Mat>* dK, std::vector<Mat>* d2K) const {
  if (!error_.empty() || z.size() != size() || !z.allFinite()) return Mat();
  const DiagonalWeights w = weights(z);
  const Index nx = A_.rows();
  const Index nu = B_.cols();
  const bool has_terminal = w.terminal.size() > 0;
  const Mat Q = w.state.asDiagonal().toDenseMatrix();
  const Mat R = w.input.asDiagonal().toDenseMatrix();
  const Mat Bt = B_.transpose();
  auto sym = [](const Mat& M) -> Mat { return 0.5 * (M + M.transpose()); };

  // Value pass (lqr.hpp's recursion), keeping what the derivative passes need per step.
  std::vector<Eigen::LLT<Mat>> S(static_cast<std::size_t>(N_));
  std::vector<Mat> K(static_cast<std::size_t>(N_)), Acl(static_cast<std::size_t>(N_));
  Mat P = (has_terminal ? w.terminal : w.state).asDiagonal().toDenseMatrix();
  for (int t = N_ - 1; t >= 0; --t) {
    const Mat PB = P * B_;
    S[t].compute(sym(R + Bt * PB));
    if (S[t].info() != Eigen::Success) return Mat();
    K[t] = -S[t].solve(PB.transpose() * A_);  // eq. 2.44
    Acl[t] = A_ + B_ * K[t];
    if (t == 0) break;
    P = sym(Q + K[t].transpose() * R * K[t] + Acl[t].transpose() * P * Acl[t]);  // eq. 2.43
  }
  if (dK == nullptr) return K[0];

  // Tangent pass, one free weight at a time. The weight is u = exp(z_j) on the diagonal entry
  // E of Q_t (t = 1..N-1), Q_N or R_t, so dQ_t, dQ_N, dR_t are u E or 0 (and, as d exp = exp,
  // so are their second derivatives in z_j). Differentiating S_t K_t = -B'P_{t+1}A:
  //   dK_t = -S_t^{-1} (B' dP_{t+1} Acl_t + dR_t K_t),      Acl_t = A + B K_t,
  // and P_t in Joseph form is stationary in K_t at the optimum (envelope), so
  //   dP_t = dQ_t + K_t' dR_t K_t + Acl_t' dP_{t+1} Acl_t.
  struct Tangent {
    Mat dQ, dQN, dR;
  };
  const int n = size();
  std::vector<Tangent> T(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const FitVariable& var = vars_[static_cast<std::size_t>(j)];
    const double u = std::exp(z(j));
    const bool on_state = var.kind == FitVariable::Kind::kState;
    const bool on_terminal =
        var.kind == FitVariable::Kind::kTerminal || (on_state && !has_terminal);
    Tangent& tj = T[static_cast<std::size_t>(j)];
    tj.dQ = Mat::Zero(nx, nx);
    tj.dQN = Mat::Zero(nx, nx);
    tj.dR = Mat::Zero(nu, nu);
    if (on_state) tj.dQ(var.index, var.index) = u;
    if (on_terminal) tj.dQN(var.index, var.index) = u;
    if (var.kind == FitVariable::Kind::kInput) tj.dR(var.index, var.index) = u;
  }
  // dPs[j][t] = dP_t (t = 1..N), dKs[j][t] = dK_t (t = 0..N-1).
  std::vector<std::vector<Mat>> dPs(static_cast<std::size_t>(n)), dKs(static_cast<std::size_t>(n));
  dK->assign(static_cast<std::size_t>(n), Mat());
  for (int j = 0; j < n; ++j) {
    const Tangent& tj = T[static_cast<std::size_t>(j)];
    std::vector<Mat>& dPj = dPs[static_cast<std::size_t>(j)];
    std::vector<Mat>& dKj = dKs[static_cast<std::size_t>(j)];
    dPj.assign(static_cast<std::size_t>(N_ + 1), Mat());
    dKj.assign(static_cast<std::size_t>(N_), Mat());
    dPj[N_] = tj.dQN;
    for (int t = N_ - 1; t >= 0; --t) {
      dKj[t] = -S[t].solve(Bt * dPj[t + 1] * Acl[t] + tj.dR * K[t]);
      if (t >= 1)
        dPj[t] =
            sym(tj.dQ + K[t].transpose() * tj.dR * K[t] + Acl[t].transpose() * dPj[t + 1] * Acl[t]);
    }
    (*dK)[static_cast<std::size_t>(j)] = dKj[0];
  }
  if (d2K == nullptr) return K[0];

  // Second-order pass, per pair (a, b), b <= a, differentiating the two tangent equations in
  // z_b (d/dz_b of K_t is dK^b_t, of Acl_t is B dK^b_t, of S_t is dS^b_t = dR^b + B'dP^b B):
  //   S d2K = -(B' d2P_{t+1} Acl + B' dP^a_{t+1} B dK^b + dR^a dK^b + dS^b dK^a [+ dR^a K])
  //   d2P_t = [dQ^a + K'dR^a K] + dK^b' dR^a K + K' dR^a dK^b
  //           + (B dK^b)' dP^a_{t+1} Acl + Acl' dP^a_{t+1} B dK^b + Acl' d2P_{t+1} Acl
  // with the bracketed terms only when a = b (the second derivative of exp).
  d2K->assign(static_cast<std::size_t>(n * (n + 1) / 2), Mat());
  for (int a = 0; a < n; ++a) {
    const Tangent& ta = T[static_cast<std::size_t>(a)];
    for (int b = 0; b <= a; ++b) {
      const Tangent& tb = T[static_cast<std::size_t>(b)];
      const std::vector<Mat>& dPa = dPs[static_cast<std::size_t>(a)];
      const std::vector<Mat>& dPb = dPs[static_cast<std::size_t>(b)];
      const std::vector<Mat>& dKa = dKs[static_cast<std::size_t>(a)];
      const std::vector<Mat>& dKb = dKs[static_cast<std::size_t>(b)];
      Mat d2P = a == b ? ta.dQN : Mat::Zero(nx, nx);
      for (int t = N_ - 1; t >= 0; --t) {
        const Mat dSb = tb.dR + Bt * dPb[t + 1] * B_;
        Mat rhs = Bt * d2P * Acl[t] + Bt * dPa[t + 1] * B_ * dKb[t] + ta.dR * dKb[t] + dSb * dKa[t];
        if (a == b) rhs += ta.dR * K[t];
        if (t == 0) {
          (*d2K)[static_cast<std::size_t>(a * (a + 1) / 2 + b)] = -S[t].solve(rhs);
          break;
        }
        const Mat BdKb = B_ * dKb[t];
        const Mat cross =
            BdKb.transpose() * dPa[t + 1] * Acl[t] + dKb[t].transpose() * ta.dR * K[t];
        Mat next = cross + cross.transpose() + Acl[t].transpose() * d2P * Acl[t];
        if (a == b) next += ta.dQ + K[t].transpose() * ta.dR * K[t];
        d2P = sym(next);
      }
    }
  }
  return K[0];
}

double GainFitObjective::cost_of(const Mat& K, double eps) const {
  if (K.rows() != K_des_.rows() || K.cols() != K_des_.cols())
    return std::numeric_limits<double>::quiet_NaN();
  double J = 0.0;
  for (Index i = 0; i < K.rows(); ++i)
    for (Index c = 0; c < K.cols(); ++c)
      if (mask_(i, c) != 0.0) J += pseudo_huber(K(i, c) - K_des_(i, c), eps);
  return J;
}

double GainFitObjective::max_abs_error(const Mat& K) const {
  if (K.rows() != K_des_.rows() || K.cols() != K_des_.cols())
    return std::numeric_limits<double>::quiet_NaN();
  return (K - K_des_).cwiseProduct(mask_).cwiseAbs().maxCoeff();
}

double GainFitObjective::value(const Vec& z, double eps, Vec* grad, Mat* hess) const {
  std::vector<Mat> dK, d2K;
  const bool first = grad != nullptr || hess != nullptr;
  const Mat K = gain(z, first ? &dK : nullptr, hess != nullptr ? &d2K : nullptr);
  if (K.size() == 0) return std::numeric_limits<double>::quiet_NaN();
  if (first) {
    // dJ/dz_a = sum phi'(d) dK^a and d2J/dz_a dz_b = sum phi''(d) dK^a dK^b + phi'(d) d2K^ab
    // over the fitted entries, phi'(d) = d / r, phi''(d) = eps^2 / r^3, r = sqrt(d^2 + eps^2).
    Mat slope = Mat::Zero(K.rows(), K.cols()), curvature = Mat::Zero(K.rows(), K.cols());
    for (Index i = 0; i < K.rows(); ++i)
      for (Index c = 0; c < K.cols(); ++c)
        if (mask_(i, c) != 0.0) {
          const double d = K(i, c) - K_des_(i, c);
          const double r = std::sqrt(d * d + eps * eps);
          slope(i, c) = d / r;
          curvature(i, c) = eps * eps / (r * r * r);
        }
    const int n = size();
    if (grad != nullptr) {
      grad->resize(n);
      for (int a = 0; a < n; ++a) (*grad)(a) = slope.cwiseProduct(dK[a]).sum();
    }
    if (hess != nullptr) {
      hess->resize(n, n);
      for (int a = 0; a < n; ++a)
        for (int b = 0; b <= a; ++b) {
          const double h =
              curvature.cwiseProduct(dK[a]).cwiseProduct(dK[b]).sum() +
              slope.cwiseProduct(d2K[static_cast<std::size_t>(a * (a + 1) / 2 + b)]).sum();
          (*hess)(a, b) = (*hess)(b, a) = h;
        }
    }
  }
  return cost_of(K, eps);
}

namespace {

using Ipopt::Index;
using Ipopt::Number;

// The fit as an unconstrained (box-bounded) Ipopt TNLP at one eps of the continuation.
class FitNlp : public Ipopt::TNLP {
 public:
  FitNlp(const GainFitObjective& objective, double eps, bool exact_hessian, const Vec& start,
         Vec& out)
      : f_(objective), eps_(eps), exact_(exact_hessian), start_(start), out_(out) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = static_cast<Index>(f_.size());
    m = 0;
    nnz_jac_g = 0;
    nnz_h_lag = exact_ ? n * (n + 1) / 2 : 0;  // dense lower triangle, or none for L-BFGS
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index, Number*, Number*) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = f_.lower()(i);
      x_u[i] = f_.upper()(i);
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool, Number*, Number*, Index, bool,
                          Number*) override {
    if (init_x) Eigen::Map<Vec>(x, n) = start_;
    return true;
  }

  bool eval_f(Index n, const Number* x, bool, Number& obj) override {
    obj = f_.value(Eigen::Map<const Vec>(x, n), eps_);
    return std::isfinite(obj);  // false makes Ipopt cut the step back
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad) override {
    Vec g;
    const double v = f_.value(Eigen::Map<const Vec>(x, n), eps_, &g);
    if (!std::isfinite(v) || !g.allFinite()) return false;
    Eigen::Map<Vec>(grad, n) = g;
    return true;
  }

  bool eval_h(Index n, const Number* x, bool, Number obj_factor, Index, const Number*, bool, Index,
              Index* rows, Index* cols, Number* values) override {
    if (values == nullptr) {
      Index k = 0;
      for (Index a = 0; a < n; ++a)
        for (Index b = 0; b <= a; ++b, ++k) {
          rows[k] = a;
          cols[k] = b;
        }
      return true;
    }
    Mat H;
    const double v = f_.value(Eigen::Map<const Vec>(x, n), eps_, nullptr, &H);
    if (!std::isfinite(v) || !H.allFinite()) return false;
    Index k = 0;
    for (Index a = 0; a < n; ++a)
      for (Index b = 0; b <= a; ++b, ++k) values[k] = obj_factor * H(a, b);
    return true;
  }

  bool eval_g(Index, const Number*, bool, Index, Number*) override { return true; }
  bool eval_jac_g(Index, const Number*, bool, Index, Index, Index*, Index*, Number*) override {
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*,
                         const Number*, Index, const Number*, const Number*, Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    out_ = Eigen::Map<const Vec>(x, n);
  }

 private:
  const GainFitObjective& f_;
  double eps_;
  bool exact_;
  Vec start_;
  Vec& out_;
};

// splitmix64: a fixed, platform-independent stream for the perturbed starts (the standard
// library's distributions differ between implementations).
std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
double uniform01(std::uint64_t& state) {
  return static_cast<double>(splitmix64(state) >> 11) * 0x1.0p-53;
}

// One Ipopt solve from z at eps; z is replaced by the end point.
Ipopt::ApplicationReturnStatus solve_stage(const GainFitObjective& f, double eps,
                                           const GainFitOptions& options, Vec& z, int& iterations) {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  Ipopt::OptionsList& opt = *app->Options();
  opt.SetIntegerValue("print_level", 0);
  opt.SetStringValue("sb", "yes");
  if (!options.exact_hessian) opt.SetStringValue("hessian_approximation", "limited-memory");
  // Dimensionless objective: each term is about |d| / max |K_des|.
  opt.SetStringValue("nlp_scaling_method", "none");
  opt.SetNumericValue("obj_scaling_factor", 1.0 / f.scale());
  opt.SetNumericValue("tol", options.tol);
  opt.SetIntegerValue("max_iter", options.max_iterations);
  // The only inequalities are the far bounds of the box: a small fixed barrier parameter
  // from the start costs nothing there and spares the re-centring that the adaptive
  // strategy does at every warm-started eps stage (several times fewer iterations).
  opt.SetStringValue("mu_strategy", "monotone");
  opt.SetNumericValue("mu_init", 1e-6);
  if (app->Initialize("") != Ipopt::Solve_Succeeded) return Ipopt::Invalid_Option;
  Vec end = z;
  Ipopt::SmartPtr<Ipopt::TNLP> nlp = new FitNlp(f, eps, options.exact_hessian, z, end);
  const Ipopt::ApplicationReturnStatus status = app->OptimizeTNLP(nlp);
  if (Ipopt::IsValid(app->Statistics()))
    iterations += static_cast<int>(app->Statistics()->IterationCount());
  // Keep the end point only if it is usable (Ipopt may stop on a failed evaluation).
  if (end.size() == z.size() && std::isfinite(f.value(end, eps))) z = end;
  return status;
}

}  // namespace

GainFitResult fit_gains(const Mat& A, const Mat& B, int N, const Mat& K_des,
                        const DiagonalWeights& initial, const GainFitOptions& options) {
  GainFitResult result;
  const GainFitObjective f(A, B, N, K_des, initial, options);
  if (!f.error().empty()) {
    result.error = f.error();
    return result;
  }
  if (options.starts < 1) {
    result.error = "starts: expected at least one starting point";
    return result;
  }
  result.eps = f.eps();
  result.scale = f.scale();
  result.normalisation = f.normalisation();
  const Vec& z0 = f.initial_point();
  const Mat K0 = f.gain(z0);
  if (K0.size() == 0) {
    result.error = "the initial weights give no LQR (R + B'PB not positive definite)";
    return result;
  }
  result.initial_cost = f.cost_of(K0, f.eps());
  result.initial_max_abs_error = f.max_abs_error(K0);

  // eps continuation: two decades per stage from 1e-1 of the gain scale down to eps.
  std::vector<double> stages;
  for (double e = 0.1 * f.scale(); e > 1.0001 * f.eps(); e *= 1e-2) stages.push_back(e);
  stages.push_back(f.eps());

  Vec best = z0;
  double best_cost = std::numeric_limits<double>::infinity();
  std::uint64_t rng = options.seed;
  for (int s = 0; s < options.starts; ++s) {
    Vec z = z0;
    if (s > 0)
      for (Index j = 0; j < z.size(); ++j)
        z(j) = std::clamp(z0(j) + std::log(10.0) * (2.0 * uniform01(rng) - 1.0), f.lower()(j),
                          f.upper()(j));
    GainFitStart start;
    start.initial_cost = f.value(z, f.eps());
    Ipopt::ApplicationReturnStatus status = Ipopt::Solve_Succeeded;
    if (f.size() > 0) {
      try {
        for (double e : stages) {
          status = solve_stage(f, e, options, z, start.iterations);
          // An exact fit is optimal for every eps; the sharper stages would only wander
          // along the directions in which K does not change.
          const Mat K = f.gain(z);
          if (status == Ipopt::Solve_Succeeded && K.size() > 0 &&
              f.max_abs_error(K) <= options.stop_relative * f.scale())
            break;
        }
        start.message = ipopt_status_text(status);
      } catch (const std::exception& e) {
        status = Ipopt::Internal_Error;
        start.message = std::string("ipopt threw: ") + e.what();
      } catch (...) {
        status = Ipopt::Internal_Error;
        start.message = "ipopt threw a non-standard exception";
      }
    } else {
      start.message = "no free weights: nothing to fit";
    }
    start.success = status == Ipopt::Solve_Succeeded;
    const Mat K = f.gain(z);
    start.cost = K.size() > 0 ? f.cost_of(K, f.eps()) : std::numeric_limits<double>::infinity();
    start.max_abs_error =
        K.size() > 0 ? f.max_abs_error(K) : std::numeric_limits<double>::infinity();
    if (start.cost < best_cost) {
      best_cost = start.cost;
      best = z;
      result.best_start = s;
    }
    result.starts.push_back(start);
    if (result.starts[static_cast<std::size_t>(result.best_start)].max_abs_error <=
            options.stop_relative * f.scale() ||
        f.size() == 0)
      break;
  }

  const GainFitStart& b = result.starts[static_cast<std::size_t>(result.best_start)];
  result.success = b.success;
  result.message = b.message;
  result.weights = f.weights(best);
  result.K = f.gain(best);
  result.cost = b.cost;
  result.max_abs_error = b.max_abs_error;
  for (int j = 0; j < f.size(); ++j)
    if (best(j) - f.lower()(j) < std::log(10.0) || f.upper()(j) - best(j) < std::log(10.0))
      result.at_bound.push_back(f.variables()[static_cast<std::size_t>(j)]);
  return result;
}

}  // namespace epc::compiler
