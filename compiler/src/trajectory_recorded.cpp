#include "epc/compiler/trajectory_recorded.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "epc/compiler/trajectory_family.hpp"

namespace epc::compiler {
double standard_normal(SplitMix64& rng) {
  // 1 - u lies in (0, 1]: the logarithm is finite.
  const double u1 = 1.0 - rng.uniform();
  const double u2 = rng.uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * kPi * u2);
}

std::string recorded_log(const Trajectory& traj, double rate, double position_noise,
                         double yaw_noise, SplitMix64& rng) {
  const long rows = static_cast<long>(std::floor(traj.duration() * rate + 1e-9)) + 1;
  std::string text = "t,px,py,pz,yaw\n";
  text.reserve(static_cast<std::size_t>(rows) * 48 + text.size());
  char line[160];
  for (long k = 0; k < rows; ++k) {
    const double t = static_cast<double>(k) / rate;
    const ReferenceSample r = traj.sample(t);
    // Separate statements: the order of the draws is part of the member.
    const double nx = standard_normal(rng);
    const double ny = standard_normal(rng);
    const double nz = standard_normal(rng);
    const double nyaw = standard_normal(rng);
    const double yaw = std::remainder(r.yaw + yaw_noise * nyaw, 2 * kPi);
    // Six decimals, as loggers write: the rounding (1 um) is far below the noise.
    std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.6f,%.6f\n", t, r.p(0) + position_noise * nx,
                  r.p(1) + position_noise * ny, r.p(2) + position_noise * nz, yaw);
    text += line;
  }
  return text;
}

CsvTrajectory record(const Trajectory& traj, const RecordedSpec& spec, SplitMix64& rng,
                     const CsvOptions& options, const std::string& name, std::string* description) {
  const double rate = rng.uniform(spec.rate_lo, spec.rate_hi);
  const double sigma = rng.uniform(spec.position_noise_lo, spec.position_noise_hi);
  const double sigma_yaw = rng.uniform(spec.yaw_noise_lo, spec.yaw_noise_hi);
  if (description) {
    std::ostringstream os;
    os.precision(4);
    os << " recorded=" << rate << "Hz noise=" << sigma << "m";
    *description = os.str();
  }
  return CsvTrajectory::parse(recorded_log(traj, rate, sigma, sigma_yaw, rng), name, options);
}

}  // namespace epc::compiler
