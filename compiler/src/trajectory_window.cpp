#include "epc/compiler/trajectory_window.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace epc::compiler {

TrajectoryWindow::TrajectoryWindow(std::shared_ptr<const Trajectory> base, double start,
                                   double duration, double scale)
    : base_(std::move(base)), start_(start), duration_(duration), scale_(scale) {
  if (!base_) throw std::invalid_argument("trajectory window: no reference");
  if (!(scale_ > 0) || !std::isfinite(scale_))
    throw std::invalid_argument("trajectory window: time scale must be positive");
  if (!(duration_ > 0) || !std::isfinite(duration_) || !std::isfinite(start_))
    throw std::invalid_argument("trajectory window: duration must be positive");
}

ReferenceSample TrajectoryWindow::sample(double t) const {
  ReferenceSample r = base_->sample(start_ + scale_ * t);
  // Chain rule of tau = start + scale t: d^k/dt^k = scale^k d^k/dtau^k.
  const double s2 = scale_ * scale_;
  r.v *= scale_;
  r.a *= s2;
  r.j *= s2 * scale_;
  r.s *= s2 * s2;
  r.yaw_rate *= scale_;
  r.yaw_acc *= s2;
  return r;
}

}  // namespace epc::compiler
