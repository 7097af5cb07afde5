#include "epc/compiler/sim/simulator.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include "epc/dynamics/rotation.hpp"

namespace epc::compiler {
namespace {

constexpr double kHalfPi = 1.57079632679489661923;

// ratio = a / b when it is a whole number >= 1 (to 1e-9 relative), else 0.
int whole_ratio(double a, double b) {
  const double r = a / b;
  const double n = std::round(r);
  if (!(n >= 1.0) || std::abs(r - n) > 1e-9 * n || n > 1e6) return 0;
  return static_cast<int>(n);
}

std::string validate_vehicle(const VehicleConfig& vehicle) {
  std::string err = vehicle.params.validate();
  if (!err.empty()) return "vehicle '" + vehicle.name + "': " + err;
  err = vehicle.actuators.validate_hover(vehicle.params);
  if (!err.empty()) return "vehicle '" + vehicle.name + "': actuators: " + err;
  return {};
}

const VehicleConfig& checked(const VehicleConfig& vehicle, const SimulatorOptions& options) {
  std::string err = validate_vehicle(vehicle);
  if (err.empty()) err = options.validate();
  if (!err.empty()) throw std::invalid_argument("Simulator: " + err);
  return vehicle;
}

}  // namespace

std::string SimulatorOptions::validate() const {
  std::ostringstream os;
  for (const auto& [name, rate] :
       {std::pair<const char*, double>{"physics_rate_hz", physics_rate_hz},
        {"inner_rate_hz", inner_rate_hz},
        {"outer_rate_hz", outer_rate_hz}}) {
    if (!(std::isfinite(rate) && rate > 0)) {
      os << name << " must be a positive rate in Hz, got " << rate;
      return os.str();
    }
  }
  if (physics_rate_hz < 1000.0) {
    os << "physics_rate_hz must be at least 1000 Hz (RK4 of the rigid body), got "
       << physics_rate_hz;
    return os.str();
  }
  if (whole_ratio(physics_rate_hz, inner_rate_hz) == 0) {
    os << "physics_rate_hz (" << physics_rate_hz << ") must be a whole multiple of inner_rate_hz ("
       << inner_rate_hz << ")";
    return os.str();
  }
  if (whole_ratio(inner_rate_hz, outer_rate_hz) == 0) {
    os << "inner_rate_hz (" << inner_rate_hz << ") must be a whole multiple of outer_rate_hz ("
       << outer_rate_hz << ")";
    return os.str();
  }
  if (!(max_tilt > 0 && max_tilt < kHalfPi)) {
    os << "max_tilt must lie in (0, pi/2) rad, got " << max_tilt;
    return os.str();
  }
  std::string err = validate_gains(gains);
  if (!err.empty()) return err;
  for (const auto& [name, std] :
       {std::pair<const char*, double>{"position_std", noise.position_std},
        {"velocity_std", noise.velocity_std},
        {"attitude_std", noise.attitude_std},
        {"rate_std", noise.rate_std}}) {
    if (!(std::isfinite(std) && std >= 0)) {
      os << "noise " << name << " must be finite and >= 0, got " << std;
      return os.str();
    }
  }
  return {};
}

Simulator::Simulator(const VehicleConfig& vehicle, const SimulatorOptions& options)
    : vehicle_(checked(vehicle, options)),
      options_(options),
      model_(vehicle.params),
      mixer_(vehicle.actuators),
      controller_(std::make_shared<PdAttitudeController>(vehicle.params, options.gains)),
      physics_per_inner_(whole_ratio(options.physics_rate_hz, options.inner_rate_hz)),
      inner_per_outer_(whole_ratio(options.inner_rate_hz, options.outer_rate_hz)),
      noise_(options.seed),
      rk4_(FullStateModel::kNx),
      x_(Vec::Zero(FullStateModel::kNx)),
      u_(Vec::Zero(FullStateModel::kNu)),
      outer_estimate_(Vec::Zero(6)),
      inner_estimate_(Vec::Zero(FullStateModel::kNx)),
      thrusts_(Vec::Zero(mixer_.rotor_count())) {
  reset(Vec::Zero(FullStateModel::kNx));
}

void Simulator::reset(const Vec& x12) {
  if (x12.size() != FullStateModel::kNx || !x12.allFinite())
    throw std::invalid_argument("Simulator::reset: expected a finite 12-state, got size " +
                                std::to_string(x12.size()));
  x_ = x12;
  time_ = 0.0;
  saturated_steps_ = 0;
  noise_.reseed(options_.seed);
  inner_estimate_ = x_;
  thrusts_.setZero();
  applied_.setZero();
  reference_ = AttitudeReference{};
  reference_.attitude = x_.segment<3>(6);
  controller_->reset(inner_period());
  draw_outer_estimate();
}

void Simulator::set_attitude_controller(std::shared_ptr<AttitudeController> controller) {
  controller_ = controller
                    ? std::move(controller)
                    : std::make_shared<PdAttitudeController>(vehicle_.params, options_.gains);
  controller_->reset(inner_period());
}

void Simulator::draw_outer_estimate() {
  for (int i = 0; i < 3; ++i) {
    outer_estimate_(i) = x_(i) + noise_.sample(options_.noise.position_std);
    outer_estimate_(3 + i) = x_(3 + i) + noise_.sample(options_.noise.velocity_std);
  }
}

void Simulator::draw_inner_estimate() {
  const EstimateNoise& n = options_.noise;
  const double stds[4] = {n.position_std, n.velocity_std, n.attitude_std, n.rate_std};
  for (int i = 0; i < FullStateModel::kNx; ++i)
    inner_estimate_(i) = x_(i) + noise_.sample(stds[i / 3]);
}

Vec3 Simulator::thrust_axis(const Vec3& f_des) const {
  const double horizontal = f_des.head<2>().norm();
  const double vertical = f_des.z();
  // Inside the tilt cone: the axis is f_des itself.
  if (vertical > 0.0 && horizontal <= std::tan(options_.max_tilt) * vertical)
    return f_des / f_des.norm();
  if (horizontal == 0.0) return Vec3::UnitZ();  // straight down or zero: stay level
  // Outside: the cone's edge in the commanded horizontal direction.
  const double s = std::sin(options_.max_tilt), c = std::cos(options_.max_tilt);
  return Vec3(s * f_des.x() / horizontal, s * f_des.y() / horizontal, c);
}

void Simulator::step_outer(const Vec3& a_cmd, double yaw_ref, double yaw_rate_ref) {
  if (!a_cmd.allFinite() || !std::isfinite(yaw_ref) || !std::isfinite(yaw_rate_ref))
    throw std::invalid_argument("Simulator::step_outer: non-finite command");
  const double m = vehicle_.params.mass, g = vehicle_.params.gravity;
  const Vec3 f_des = m * (a_cmd + g * Vec3::UnitZ());  // eq. 2.13 solved for u1 z_B
  const Vec3 z_d = thrust_axis(f_des);
  const double dt_physics = physics_period();
  const double t_outer = time_;

  for (int k = 0; k < inner_per_outer_; ++k) {
    const double t_inner = t_outer + k * inner_period();
    draw_inner_estimate();
    const Mat3 R =
        rotation_world_from_body(inner_estimate_(6), inner_estimate_(7), inner_estimate_(8));

    // Desired frame: z along z_d, x in the vertical plane of the heading.
    const double yaw = yaw_ref + yaw_rate_ref * (t_inner - t_outer);
    const Vec3 heading(std::cos(yaw), std::sin(yaw), 0.0);
    const Vec3 y_d = z_d.cross(heading).normalized();  // |tilt| < pi/2: never parallel
    const Vec3 x_d = y_d.cross(z_d);
    // ZYX Euler angles of [x_d y_d z_d] (inverse of eq. 2.3).
    reference_.attitude =
        Vec3(std::atan2(y_d.z(), z_d.z()), std::asin(-x_d.z()), std::atan2(x_d.y(), x_d.x()));
    reference_.body_rates = Vec3(0.0, 0.0, yaw_rate_ref * z_d.z());  // eq. 2.19
    reference_.angular_acceleration.setZero();

    Wrench command;
    command(0) = std::max(0.0, f_des.dot(R.col(2)));
    command.tail<3>() = controller_->torque(inner_estimate_, reference_);
    const bool saturated = mixer_.mix(command, thrusts_);
    applied_ = mixer_.wrench(thrusts_);
    u_ = applied_;

    for (int i = 0; i < physics_per_inner_; ++i) {
      rk4_step(model_, x_, u_, dt_physics, 1, x_, rk4_);  // eq. 2.4-2.9, wrench held
      if (saturated) ++saturated_steps_;
    }
    time_ = t_outer + (k + 1) * inner_period();
  }
  time_ = t_outer + outer_period();
  draw_outer_estimate();
}

void Simulator::step_physics(const Wrench& wrench, double dt) {
  u_ = wrench;
  rk4_step(model_, x_, u_, dt, 1, x_, rk4_);
  time_ += dt;
}

}  // namespace epc::compiler
