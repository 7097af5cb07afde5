#pragma once
// Reproducible Gaussian noise for simulated state estimates.
#include <cstdint>
#include <random>

namespace epc::compiler {

/// Standard normal samples from std::mt19937_64 through the Box-Muller transform.
///
/// std::normal_distribution's algorithm is left to the standard library, so the same seed
/// gives different streams on different platforms; the engine is fully specified, and the
/// transform here uses only the engine's raw 64-bit output, log, sqrt, sin and cos. Same seed
/// -> same sequence. Does not allocate.
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed = 0) { reseed(seed); }

  /// Restarts the stream as if freshly constructed with `seed`.
  void reseed(std::uint64_t seed);

  /// One N(0, 1) sample.
  double standard_normal();

  /// One N(0, std^2) sample; std = 0 returns exactly 0 without consuming the stream.
  double sample(double std) { return std > 0.0 ? std * standard_normal() : 0.0; }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace epc::compiler
