#include "epc/compiler/sim/noise.hpp"

#include <cmath>

namespace epc::compiler {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

// A uniform double in [0, 1) from the top 53 bits of one engine output.
double unit_interval(std::mt19937_64& engine) {
  return static_cast<double>(engine() >> 11) * 0x1.0p-53;
}

}  // namespace

void GaussianNoise::reseed(std::uint64_t seed) {
  engine_.seed(seed);
  spare_ = 0.0;
  has_spare_ = false;
}

double GaussianNoise::standard_normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // Box-Muller: u1 in (0, 1] keeps the logarithm finite.
  const double u1 = 1.0 - unit_interval(engine_);
  const double u2 = unit_interval(engine_);
  const double radius = std::sqrt(-2.0 * std::log(u1));
  const double angle = kTwoPi * u2;
  spare_ = radius * std::sin(angle);
  has_spare_ = true;
  return radius * std::cos(angle);
}

}  // namespace epc::compiler
