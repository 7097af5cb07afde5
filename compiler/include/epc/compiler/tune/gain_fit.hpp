#pragma once
// Gain tuning of the MPC weights against a desired state feedback (report section 2.5.1,
// eq. 2.45, Alg. 2): find diagonal weights Q, R whose finite-horizon LQR first-input gain K_0
// (tune/lqr.hpp, the unconstrained MPC's gain) is as close as possible to K_des, typically the
// state-feedback form of a tuned PD controller (pd_state_feedback).
//
// The fit, solved by Ipopt:
//
//   min_z  J(z) = sum_{(i,j) in mask} phi(K_0(w(z))_ij - K_des_ij)                (eq. 2.45)
//   phi(d)     = sqrt(d^2 + eps^2) - eps                 (pseudo-Huber: a smooth |d|)
//   w(z)       = exp(z)   for the free diagonal weights (state, input, terminal)
//
// - Log space keeps every weight positive without constraints, and makes a step a relative
//   change, the natural measure for weights spanning decades.
// - phi replaces the report's |d|, which is not differentiable at d = 0, exactly where an
//   exact fit ends. |phi(d) - |d|| <= eps, and phi is quadratic (d^2 / (2 eps)) for |d| << eps.
//   eps = eps_relative * max |K_des| (default 1e-6), so the smoothing is far below any gain
//   difference that matters. The solver walks down a short sequence of eps (continuation:
//   1e-1, 1e-3, 1e-5 ... of max |K_des|, then eps, each stage warm-started from the last) so
//   that the early iterations see a smooth function and the last one the requested sharp one;
//   a stage that already fits exactly ends the sequence (an exact fit is optimal for any eps).
// - The free weights stay within a box about their subsystem's held weight (weight_range):
//   where J keeps falling as a weight goes to 0 or infinity (a gain no LQR reaches), the
//   solver stops at the edge (GainFitResult::at_bound) instead of crawling along the flat
//   asymptote.
// - Scale invariance: K_t is unchanged when every Q_k, Q_N and R_k is multiplied by the same
//   c > 0 (P_t scales by c and cancels in eq. 2.44). The fit therefore keeps one weight fixed.
//   More precisely the invariance holds separately for every subsystem that the structure of
//   (A, B) decouples from the rest (for the outer loop: each axis), so one weight is fixed per
//   decoupled subsystem: its first input weight, at its value in the initial weights. The
//   initial weights are the normalisation: scale them to choose the scale of the result.
//   Weights of a subsystem with no input, or none of whose gains enter the fit, do not change
//   K's fitted entries and are kept fixed too.
// - Derivatives: forward mode through the Riccati recursion, first order (dP_t, dK_t per free
//   weight) for the gradient and second order (per pair of weights) for the exact Hessian, so
//   Ipopt takes Newton steps (its inertia correction handles the non-convexity). The
//   limited-memory quasi-Newton Hessian is an option.
// - Local minima: a small deterministic multistart (the initial weights, then seeded
//   perturbations of them by up to a factor 10 each); the best start wins.
#include <cstdint>
#include <string>
#include <vector>

#include "epc/compiler/tune/lqr.hpp"
#include "epc/mpc/problem.hpp"
#include "epc/types.hpp"

namespace epc::compiler {

/// The diagonal weights of the project's MPC, as in a problem config's `weights` block.
struct DiagonalWeights {
  Vec state;     ///< nx: diagonal of Q_k on x_1..x_{N-1} (and on x_N when terminal is empty)
  Vec input;     ///< nu: diagonal of R_k on u_0..u_{N-1}, positive
  Vec terminal;  ///< nx: diagonal of Q_N on x_N; empty = the same as state
};

/// The LQR (finite_horizon_lqr) of the MPC with these weights on (A, B) over N steps: Q_k =
/// diag(state) on x_1..x_{N-1}, Q_N = diag(terminal or state), R_k = diag(input). Allocates.
LqrGains lqr_of_weights(const Mat& A, const Mat& B, int N, const DiagonalWeights& weights);

/// A per-axis PD law written as a state feedback u = K x (Alg. 2, line 2).
struct PdFeedback {
  Mat K;              ///< nu x nx: -G^{-1} [diag(kp) diag(kd)]
  Mat input_map;      ///< nu x nu: G^{-1}, the input that gives a unit acceleration per axis
  std::string error;  ///< empty on success; else why the model has no PD form
  bool ok() const { return error.empty(); }
};

/// The state feedback of a PD controller per axis on a model that is a chain of double
/// integrators per input: nx = 2 nu, state [q; qdot] (q: nu coordinates), and the ZOH
/// discretization (A, B, step dt) of  qddot = G u  with G invertible, i.e.
///   A = [I  dt I; 0  I],   B = [dt^2/2 G; dt G]   (checked to 1e-9 relative).
/// The PD law is qddot_des = -kp q - kd qdot per axis, so u = G^{-1} qddot_des and
///   K_des = -G^{-1} [diag(kp)  diag(kd)].
/// Outer loop (q = position, u = acceleration, G = I): K_des = -[kp I, kd I]. Inner loop
/// (q = Euler angles at hover, u = torque, G = J^{-1}): tau = J (-kp e - kd w), K_des =
/// -J [kp, kd]. The full-state model (nx = 12, nu = 4) has no such form: error. kp, kd: nu,
/// finite. Allocates.
PdFeedback pd_state_feedback(const Mat& A, const Mat& B, double dt, const Vec& kp, const Vec& kd);
/// The same on an MPC problem's A, B and dt.
PdFeedback pd_state_feedback(const MpcProblem& problem, const Vec& kp, const Vec& kd);

struct GainFitOptions {
  /// eps of phi relative to max |K_des| over the fitted entries (absolute when K_des is 0).
  double eps_relative = 1e-6;
  /// Starting points of the multistart (>= 1); the first is the initial weights.
  int starts = 4;
  /// Seed of the perturbed starting points (deterministic: same seed, same starts).
  std::uint64_t seed = 20250245;
  /// Stop the multistart once a start fits every entry to this fraction of max |K_des|.
  double stop_relative = 1e-9;
  /// The free weights stay within [w_n / range, w_n * range] of their subsystem's normalising
  /// weight w_n. The bound matters where J keeps falling as a weight goes to 0 (or infinity):
  /// at 1e-6 of the others a weight has no visible effect, and the solver stops there instead
  /// of crawling along the flat asymptote.
  double weight_range = 1e6;
  /// Newton with the exact Hessian of J (second-order derivative of the recursion); false:
  /// Ipopt's limited-memory quasi-Newton (slower here: many more iterations).
  bool exact_hessian = true;
  /// Ipopt: iterations per solve and its `tol` on the objective scaled by 1 / max |K_des|.
  int max_iterations = 3000;
  double tol = 1e-8;
  /// nu x nx, entries 0 or 1: the entries of K that enter J (e.g. the axes being tuned);
  /// empty = all.
  Mat mask;
  /// nx and nu flags: which state (and terminal) and input weights may change; empty = all.
  /// Weights not free keep their initial values.
  std::vector<bool> free_state;
  std::vector<bool> free_input;
};

/// Which weight a decision variable is.
struct FitVariable {
  enum class Kind { kState, kInput, kTerminal };
  Kind kind = Kind::kState;
  int index = 0;
};

/// The objective of the fit on its free log-weights z, exposed for checking (gradient against
/// finite differences) and used by fit_gains. Allocates.
class GainFitObjective {
 public:
  /// A: nx x nx, B: nx x nu, N >= 1, K_des: nu x nx, initial: weights of the right sizes
  /// (state >= 0, input > 0, terminal empty or nx, >= 0). A bad argument leaves error()
  /// non-empty and size() 0.
  GainFitObjective(const Mat& A, const Mat& B, int N, const Mat& K_des,
                   const DiagonalWeights& initial, const GainFitOptions& options = {});

  const std::string& error() const { return error_; }
  /// Number of free log-weights.
  int size() const { return static_cast<int>(vars_.size()); }
  const std::vector<FitVariable>& variables() const { return vars_; }
  /// Weights held fixed to remove the scale invariance (one per decoupled subsystem).
  const std::vector<FitVariable>& normalisation() const { return normalisation_; }
  /// log of the initial free weights (a zero initial state weight starts at its subsystem's
  /// normalising weight; one outside the box on its edge).
  const Vec& initial_point() const { return z0_; }
  /// Ipopt's box on z: log of the subsystem's normalising weight +- log(options.weight_range).
  const Vec& lower() const { return lower_; }
  const Vec& upper() const { return upper_; }
  /// max |K_des| over the fitted entries (1 when they are all zero).
  double scale() const { return scale_; }
  /// The absolute eps of phi for the options' eps_relative.
  double eps() const { return eps_; }
  const Mat& mask() const { return mask_; }
  const Mat& desired() const { return K_des_; }

  /// The weights at z (size()).
  DiagonalWeights weights(const Vec& z) const;
  /// K_0 at z; with dK non-null also dK_0/dz_a (nu x nx each, size() entries), with d2K also
  /// (dK non-null) d2K_0/dz_a dz_b for b <= a at index a (a + 1) / 2 + b. Empty on a step
  /// whose R + B'PB is not positive definite.
  Mat gain(const Vec& z, std::vector<Mat>* dK = nullptr, std::vector<Mat>* d2K = nullptr) const;
  /// J(z) of eq. 2.45 with phi at `eps`; with grad non-null also dJ/dz (size()), with hess
  /// non-null also d2J/dz2 (size() x size()). NaN where gain() fails.
  double value(const Vec& z, double eps, Vec* grad = nullptr, Mat* hess = nullptr) const;
  /// J for a gain K (nu x nx) at `eps`, and max |K - K_des| over the fitted entries.
  double cost_of(const Mat& K, double eps) const;
  double max_abs_error(const Mat& K) const;

 private:
  Mat A_, B_, K_des_, mask_;
  int N_ = 0;
  DiagonalWeights initial_;
  std::vector<FitVariable> vars_, normalisation_;
  Vec z0_, lower_, upper_;
  double scale_ = 1.0, eps_ = 0.0;
  std::string error_;
};

/// One starting point of the multistart.
struct GainFitStart {
  double initial_cost = 0;   ///< J at the start (final eps)
  double cost = 0;           ///< J at its end (final eps)
  double max_abs_error = 0;  ///< max |K_0 - K_des| at its end
  bool success = false;      ///< Ipopt returned Solve_Succeeded on the last eps stage it ran
  int iterations = 0;        ///< Ipopt iterations over all eps stages
  std::string message;       ///< Ipopt's status of the last stage, in words
};

struct GainFitResult {
  /// Empty when the problem was well posed; else what was wrong (nothing else is set).
  std::string error;
  bool success = false;              ///< the best start's last Ipopt solve returned Solve_Succeeded
  std::string message;               ///< its status in words
  DiagonalWeights weights;           ///< fitted weights (terminal empty if the initial one was)
  Mat K;                             ///< nu x nx: K_0 of the fitted weights
  double cost = 0;                   ///< J (eq. 2.45 with phi at eps) at the fitted weights
  double initial_cost = 0;           ///< J at the initial weights
  double max_abs_error = 0;          ///< max |K - K_des| over the fitted entries
  double initial_max_abs_error = 0;  ///< the same at the initial weights
  double eps = 0;                    ///< the absolute eps of phi
  double scale = 0;                  ///< max |K_des| over the fitted entries
  int best_start = 0;
  std::vector<GainFitStart> starts;  ///< every start that ran, in order
  std::vector<FitVariable> normalisation;
  /// Fitted weights that ended near the edge of the weight_range box (within a factor 10; the
  /// barrier keeps the solver off the edge itself): J still falls toward 0 or infinity there,
  /// where the weight's effect on K vanishes.
  std::vector<FitVariable> at_bound;
};

/// Fits the free diagonal weights so that K_0 matches K_des (eq. 2.45) with Ipopt, from
/// `initial` and options.starts - 1 perturbations of it. Arguments as GainFitObjective.
/// Prints nothing; never throws for a bad argument (result.error). Allocates; offline only.
GainFitResult fit_gains(const Mat& A, const Mat& B, int N, const Mat& K_des,
                        const DiagonalWeights& initial, const GainFitOptions& options = {});

}  // namespace epc::compiler
