#pragma once
// Ranges a stored MPC problem and its fallback must lie in, checked by MpcProblem::validate
// (hence Database::create) and the artifact loader: the runtime's side of what the config
// reader refuses, so that a problem the compiler would not build is one the runtime does not
// load (docs/validate.md lists them).

namespace epc {

/// Prediction step dt [s], also the range a problem config may give (the compiler's kMinDt
/// and kMaxDt are these): below 0.1 ms the zero-order-hold input matrix B = O(dt) rounds
/// towards zero next to A = I + O(dt); above 10 s a multirotor's motion is not predicted at
/// all. A stored dt outside it (1e20 stored A = 0 and B = 0) is refused. The shipped problems
/// use 0.005, 0.025 and 0.1 s.
inline constexpr double kMinPredictionStep = 1e-4;
inline constexpr double kMaxPredictionStep = 10.0;

/// Fallback QP (FallbackSpec): the add/drop steps it may spend in one control tick bound the
/// tick's worst case, so a stored bound above this one is refused rather than trusted.
inline constexpr int kMaxFallbackIterations = 10000;
/// Slack penalty of the soft state rows: beyond 1e12 it dwarfs every MPC weight by so much
/// that the soft QP's Hessian loses the weights in rounding.
inline constexpr double kMaxFallbackSlackWeight = 1e12;

}  // namespace epc
