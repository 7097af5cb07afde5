#include "epc/compiler/sim/simulator.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include "epc/control/feedforward.hpp"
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
  if (has_wind) {
    err = wind.validate();
    if (!err.empty()) return err;
  }
  return uncertainty.validate();
}

Simulator::ReferenceStore::ReferenceStore()
    : horizon(static_cast<std::size_t>(kMaxReferenceHorizon) + 1) {
  reference.horizon = horizon.data();
  reference.horizon_size = 1;
}

Simulator::ReferenceStore::ReferenceStore(const ReferenceStore& other)
    : reference(other.reference), horizon(other.horizon) {
  reference.horizon = horizon.data();
}

Simulator::ReferenceStore& Simulator::ReferenceStore::operator=(const ReferenceStore& other) {
  reference = other.reference;
  horizon = other.horizon;  // same size: no reallocation
  reference.horizon = horizon.data();
  return *this;
}

Simulator::Simulator(const VehicleConfig& vehicle, const SimulatorOptions& options)
    : vehicle_(checked(vehicle, options)),
      options_(options),
      body_(vehicle.params, options),
      wind_field_(options.has_wind ? options.wind : WindConfig{}),
      wind_noise_(options.seed ^ 0x77696e64ull),  // "wind"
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
      outer_std_(Vec::Zero(6)),
      inner_std_(Vec::Zero(FullStateModel::kNx)),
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
  wind_noise_.reseed(options_.seed ^ 0x77696e64ull);
  body_.wind.setZero();
  draw_wind();  // the wind at the start position holds until the first inner tick
  inner_estimate_ = x_;
  thrusts_.setZero();
  applied_.setZero();
  store_.reference = AttitudeReference{};
  store_.reference.attitude = x_.segment<3>(6);
  store_.horizon[0] = store_.reference.current();
  store_.reference.horizon = store_.horizon.data();
  store_.reference.horizon_size = 1;
  controller_->reset(inner_period());
  draw_outer_estimate();
}

void Simulator::check_controller(const AttitudeController& controller) {
  const int n = controller.reference_horizon();
  if (n < 0 || n > kMaxReferenceHorizon)
    throw std::invalid_argument(
        "Simulator: the attitude controller asks for a reference horizon "
        "of " +
        std::to_string(n) + " steps; expected 0.." + std::to_string(kMaxReferenceHorizon));
  const double dt = controller.reference_step();
  if (n > 0 && !(std::isfinite(dt) && dt > 0))
    throw std::invalid_argument(
        "Simulator: the attitude controller's reference step must be positive and finite, got " +
        std::to_string(dt));
}

void Simulator::set_attitude_controller(std::shared_ptr<AttitudeController> controller) {
  if (controller) check_controller(*controller);
  controller_ = controller
                    ? std::move(controller)
                    : std::make_shared<PdAttitudeController>(vehicle_.params, options_.gains);
  controller_->reset(inner_period());
}

void Simulator::kick(const Vec3& dp, const Vec3& dv) {
  x_.head<3>() += dp;
  x_.segment<3>(3) += dv;
  inner_estimate_.head<3>() += dp;
  inner_estimate_.segment<3>(3) += dv;
  draw_outer_estimate();
}

void Simulator::draw_outer_estimate() {
  const double scale = options_.uncertainty.scale(time_, x_.head<3>());
  for (int i = 0; i < 3; ++i) {
    outer_std_(i) = scale * options_.noise.position_std;
    outer_std_(3 + i) = scale * options_.noise.velocity_std;
  }
  for (int i = 0; i < 3; ++i) {  // interleaved draws: the stream of the plain noise model
    outer_estimate_(i) = x_(i) + noise_.sample(outer_std_(i));
    outer_estimate_(3 + i) = x_(3 + i) + noise_.sample(outer_std_(3 + i));
  }
}

void Simulator::draw_inner_estimate() {
  const EstimateNoise& n = options_.noise;
  const double scale = options_.uncertainty.scale(time_, x_.head<3>());
  const double stds[4] = {n.position_std, n.velocity_std, n.attitude_std, n.rate_std};
  for (int i = 0; i < FullStateModel::kNx; ++i) {
    inner_std_(i) = scale * stds[i / 3];
    inner_estimate_(i) = x_(i) + noise_.sample(inner_std_(i));
  }
}

void Simulator::draw_wind() {
  if (!options_.has_wind) return;
  body_.wind = wind_field_.velocity(x_.head<3>(), wind_noise_);  // eq. 4.11, held for the tick
}

Simulator::DisturbedBody::DisturbedBody(const VehicleParams& params, const SimulatorOptions& o)
    : body(params), windy(o.has_wind), drag(o.wind.drag) {}

void Simulator::DisturbedBody::f(ConstVecRef x, ConstVecRef u, VecRef xdot) const {
  body.f(x, u, xdot);
  if (!windy) return;
  const Mat3 R = rotation_world_from_body(x(6), x(7), x(8));
  xdot.segment<3>(3) += WindField::drag_acceleration(R, x.segment<3>(3), wind, drag, body.mass());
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

bool Simulator::inside_tilt_cone(const Vec3& f_des) const {
  const double horizontal = f_des.head<2>().norm();
  const double vertical = f_des.z();
  return vertical > 0.0 && horizontal <= std::tan(options_.max_tilt) * vertical;
}

Vec3 Simulator::plan_acceleration(const OuterCommand& command, double s) const {
  if (command.plan_steps <= 0) return command.acceleration;
  // a_i holds over [i plan_dt, (i + 1) plan_dt): the zero-order hold the outer model predicts
  // with. A sample within 1e-9 steps of a boundary belongs to the later step, so that sums of
  // inner periods that land on a boundary up to rounding are not assigned by their rounding.
  const double steps = std::floor(s / command.plan_dt + 1e-9);
  const int last = command.plan_steps - 1;
  const int i = steps <= 0.0 ? 0 : (steps >= last ? last : static_cast<int>(steps));
  const double* a = command.plan + 3 * i;
  return Vec3(a[0], a[1], a[2]);
}

void Simulator::desired_target(const OuterCommand& command, const Vec3& a, const Vec3& f_des,
                               const Vec3& z_d, double s, AttitudeTarget& target,
                               Vec3& angular_acceleration) const {
  // Heading and its rate at s into the period. The yaw_acc terms are only formed when it is
  // non-zero, so that step_outer(a, yaw, rate) keeps its arithmetic exactly.
  double yaw = command.yaw + command.yaw_rate * s;
  double yaw_rate = command.yaw_rate;
  if (command.yaw_acc != 0.0) {
    yaw += 0.5 * command.yaw_acc * s * s;
    yaw_rate += command.yaw_acc * s;
  }
  // Desired frame about z_d: y_d orthogonal to the heading x_C, so x_d is x_C projected on the
  // plane orthogonal to z_d. (Flatness's frame, x_B orthogonal to y_C, has the same z axis and
  // ZYX yaw psi; this one keeps the ZYX pitch small at large tilts off the heading, away from
  // the Euler singularity, which the attitude MPC's Euler-angle model needs: docs/cascaded.md.)
  const Vec3 heading(std::cos(yaw), std::sin(yaw), 0.0);
  const Vec3 y_d = z_d.cross(heading).normalized();  // |tilt| < pi/2: never parallel
  const Vec3 x_d = y_d.cross(z_d);
  // ZYX Euler angles of [x_d y_d z_d] (inverse of eq. 2.3).
  target.attitude =
      Vec3(std::atan2(y_d.z(), z_d.z()), std::asin(-x_d.z()), std::atan2(x_d.y(), x_d.x()));
  target.body_rates = Vec3(0.0, 0.0, yaw_rate * z_d.z());  // eq. 2.19
  angular_acceleration.setZero();
  if (command.attitude_feedforward && inside_tilt_cone(f_des)) {
    // Flatness (eq. 2.12-2.24) gives the angular velocity and acceleration of its own frame,
    // which has the same thrust axis z_d; its heading convention turns it about z_d against
    // [x_d y_d z_d] (not at all for a tilt along the heading's axes, 0.76 rad at a 1.4 rad
    // diagonal tilt). The world-frame vectors are re-expressed in the desired frame; the rate
    // of that angle is neglected.
    FlatOutput flat;
    flat.a = a;
    flat.j = command.jerk;
    flat.s = command.snap;
    flat.yaw = yaw;
    flat.yaw_rate = yaw_rate;
    flat.yaw_acc = command.yaw_acc;
    Feedforward ff;
    flat_feedforward(vehicle_.params, flat, ff);
    if (!ff.singular) {
      Mat3 Rd;
      Rd.col(0) = x_d;
      Rd.col(1) = y_d;
      Rd.col(2) = z_d;
      const Mat3 to_desired = Rd.transpose() * ff.rotation;
      target.body_rates = to_desired * ff.body_rates;
      angular_acceleration = to_desired * ff.angular_acceleration;
    }
  }
  const Mat3& I = vehicle_.params.inertia;
  const Vec3& w = target.body_rates;
  target.torque = I * angular_acceleration + w.cross(I * w);  // eq. 2.7-2.8
}

void Simulator::step_outer(const Vec3& a_cmd, double yaw_ref, double yaw_rate_ref) {
  OuterCommand command;
  command.acceleration = a_cmd;
  command.yaw = yaw_ref;
  command.yaw_rate = yaw_rate_ref;
  step_outer(command);
}

void Simulator::step_outer(const OuterCommand& command) {
  if (!command.acceleration.allFinite() || !std::isfinite(command.yaw) ||
      !std::isfinite(command.yaw_rate) || !std::isfinite(command.yaw_acc) ||
      !command.jerk.allFinite() || !command.snap.allFinite())
    throw std::invalid_argument("Simulator::step_outer: non-finite command");
  if (command.plan_steps < 0 || (command.plan_steps > 0 && command.plan == nullptr))
    throw std::invalid_argument(
        "Simulator::step_outer: plan_steps must be >= 0, with a plan of "
        "3 plan_steps accelerations when positive");
  if (command.plan_steps > 0) {
    if (!(std::isfinite(command.plan_dt) && command.plan_dt > 0))
      throw std::invalid_argument("Simulator::step_outer: plan_dt must be positive and finite");
    for (int i = 0; i < 3 * command.plan_steps; ++i)
      if (!std::isfinite(command.plan[i]))
        throw std::invalid_argument("Simulator::step_outer: non-finite plan entry");
  }
  const double m = vehicle_.params.mass, g = vehicle_.params.gravity;
  const Vec3& a_cmd = command.acceleration;
  const Vec3 f_des = m * (a_cmd + g * Vec3::UnitZ());  // eq. 2.13 solved for u1 z_B
  const Vec3 z_d = thrust_axis(f_des);
  const double dt_physics = physics_period();
  const double t_outer = time_;
  const int horizon_steps = controller_->reference_horizon();
  const double horizon_dt = horizon_steps > 0 ? controller_->reference_step() : 0.0;

  for (int k = 0; k < inner_per_outer_; ++k) {
    const double t_inner = t_outer + k * inner_period();
    draw_inner_estimate();
    draw_wind();
    const Mat3 R =
        rotation_world_from_body(inner_estimate_(6), inner_estimate_(7), inner_estimate_(8));

    const double s = t_inner - t_outer;
    AttitudeTarget& current = store_.horizon[0];
    desired_target(command, a_cmd, f_des, z_d, s, current, store_.reference.angular_acceleration);
    store_.reference.attitude = current.attitude;
    store_.reference.body_rates = current.body_rates;
    store_.reference.torque = current.torque;
    // The horizon of a predictive attitude loop: the plan sampled at the controller's own
    // step, in time from the start of the period (see step_outer's contract).
    Vec3 unused_acceleration;
    for (int j = 1; j <= horizon_steps; ++j) {
      const double sj = s + j * horizon_dt;
      const Vec3 a = plan_acceleration(command, sj);
      const Vec3 f = m * (a + g * Vec3::UnitZ());
      desired_target(command, a, f, thrust_axis(f), sj, store_.horizon[static_cast<std::size_t>(j)],
                     unused_acceleration);
    }
    store_.reference.horizon = store_.horizon.data();
    store_.reference.horizon_size = horizon_steps + 1;
    store_.reference.horizon_dt = horizon_dt;

    Wrench wrench_command;
    wrench_command(0) = std::max(0.0, f_des.dot(R.col(2)));
    controller_->set_estimate_std(inner_std_);
    wrench_command.tail<3>() = controller_->torque(inner_estimate_, store_.reference);
    const bool saturated = mixer_.mix(wrench_command, thrusts_);
    applied_ = mixer_.wrench(thrusts_);
    u_ = applied_;

    for (int i = 0; i < physics_per_inner_; ++i) {
      rk4_step(body_, x_, u_, dt_physics, 1, x_, rk4_);  // eq. 2.4-2.9, wrench held
      if (saturated) ++saturated_steps_;
    }
    time_ = t_outer + (k + 1) * inner_period();
  }
  time_ = t_outer + outer_period();
  draw_outer_estimate();
}

void Simulator::step_physics(const Wrench& wrench, double dt) {
  u_ = wrench;
  rk4_step(body_, x_, u_, dt, 1, x_, rk4_);
  time_ += dt;
}

}  // namespace epc::compiler
