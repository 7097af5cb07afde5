#pragma once
// Recorded-style references: any reference as a flight log delivers it. The reference is
// sampled at a logger's rate, Gaussian measurement noise is added to the positions and the
// yaw, the yaw is wrapped to (-pi, pi], and the log goes through the same CSV import a
// user's log takes (CsvTrajectory::parse: smoothing spline, derivatives of the smoothed
// positions). An exploration that flies these meets the derivative noise and the smoothing
// lag of real logs, which no analytic family has.
#include <string>

#include "epc/compiler/trajectory.hpp"
#include "epc/compiler/trajectory_csv.hpp"

namespace epc::compiler {

class SplitMix64;

/// The `recorded:` block of a family (docs/trajectories.md, "Recorded-style members").
/// Each range is drawn once per member; enabled is false without the block.
struct RecordedSpec {
  bool enabled = false;
  double rate_lo = 10, rate_hi = 100;                          ///< sample rate [Hz]
  double position_noise_lo = 0.001, position_noise_hi = 0.03;  ///< sigma per axis [m]
  double yaw_noise_lo = 0.002, yaw_noise_hi = 0.03;            ///< sigma [rad]
};

/// A standard normal draw (Box-Muller on two uniforms of the stream).
double standard_normal(SplitMix64& rng);

/// The CSV text (t,px,py,pz,yaw) of `traj` sampled at `rate` Hz from 0 to its duration,
/// with the noise added; exposed for tests.
std::string recorded_log(const Trajectory& traj, double rate, double position_noise,
                         double yaw_noise, SplitMix64& rng);

/// `traj` as a recorded log: rate and noise drawn from `spec` with `rng`, imported through
/// CsvTrajectory::parse with `options` (name: the file name used in messages).
/// `description` (optional) receives " recorded=R Hz noise=S m".
CsvTrajectory record(const Trajectory& traj, const RecordedSpec& spec, SplitMix64& rng,
                     const CsvOptions& options, const std::string& name,
                     std::string* description = nullptr);

}  // namespace epc::compiler
