#include "epc/compiler/actuators.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Dense>

namespace epc::compiler {
namespace {

// The report's hexarotor (section 2.6): 3.86 kg, taken with the default gravity.
constexpr double kReferenceMass = 3.86;
constexpr double kReferenceGravity = 9.81;
constexpr double kReferenceArmLength = 0.4;         // m, as in the inertia estimate
constexpr double kReferenceMaxThrust = 13.0;        // N per rotor: 78 N total, 2.06 m g
constexpr double kReferenceMinThrust = 0.4;         // N per rotor: idle spin (~3 % of max)
constexpr double kReferenceYawCoefficient = 0.016;  // m: torque/thrust of a 13" propeller

// P = A' (A A')^-1, the minimum-norm right inverse of a full-row-rank A.
Mat right_pseudo_inverse(const Mat& A) {
  const Mat AAt = A * A.transpose();
  return A.transpose() * AAt.ldlt().solve(Mat::Identity(A.rows(), A.rows()));
}

}  // namespace

Mat ActuatorConfig::allocation() const {
  const Index n = static_cast<Index>(rotors.size());
  Mat A(4, n);
  for (Index i = 0; i < n; ++i) {
    const Rotor& r = rotors[static_cast<std::size_t>(i)];
    A(0, i) = 1.0;
    A(1, i) = r.position.y();
    A(2, i) = -r.position.x();
    A(3, i) = -r.spin * yaw_moment_coefficient;
  }
  return A;
}

std::string ActuatorConfig::validate() const {
  std::ostringstream os;
  if (rotors.size() < 4) {
    os << "at least 4 rotors are needed to control thrust and three torques, got " << rotors.size();
    return os.str();
  }
  for (std::size_t i = 0; i < rotors.size(); ++i) {
    if (!rotors[i].position.allFinite()) {
      os << "rotor " << i << ": the position must be finite";
      return os.str();
    }
    if (rotors[i].spin != 1.0 && rotors[i].spin != -1.0) {
      os << "rotor " << i << ": spin must be +1 (counter-clockwise) or -1 (clockwise), got "
         << rotors[i].spin;
      return os.str();
    }
  }
  if (!(std::isfinite(max_thrust) && max_thrust > 0))
    return "max_thrust must be a positive number of newtons per rotor";
  if (!(std::isfinite(min_thrust) && min_thrust >= 0 && min_thrust < max_thrust))
    return "min_thrust must satisfy 0 <= min_thrust < max_thrust";
  if (!(std::isfinite(yaw_moment_coefficient) && yaw_moment_coefficient > 0))
    return "yaw_moment_coefficient must be positive (N m of yaw per N of thrust)";

  const Mat A = allocation();
  const Eigen::JacobiSVD<Mat> svd(A);
  const Vec& sv = svd.singularValues();
  if (!(sv(3) > 1e-9 * sv(0))) {
    os << "the rotor layout cannot produce every wrench: its allocation matrix has rank < 4 "
          "(singular values "
       << sv.transpose() << "); rotors must not all lie on one line and spins must differ";
    return os.str();
  }
  const Mat P = right_pseudo_inverse(A);
  double lower_collective = 0.0, upper_collective = INFINITY;
  for (Index i = 0; i < P.rows(); ++i) {
    if (!(P(i, 0) > 1e-9)) {
      os << "rotor " << i << " gets no positive share of the collective thrust: the centre "
         << "of mass must lie inside the rotor layout";
      return os.str();
    }
    lower_collective = std::max(lower_collective, min_thrust / P(i, 0));
    upper_collective = std::min(upper_collective, max_thrust / P(i, 0));
  }
  if (!(lower_collective < upper_collective))
    return "no collective thrust alone fits the per-rotor limits: the rotors' thrust shares "
           "differ too much for min_thrust/max_thrust";
  return {};
}

std::string ActuatorConfig::validate_hover(const VehicleParams& vehicle) const {
  std::string err = validate();
  if (!err.empty()) return err;
  const Mat P = right_pseudo_inverse(allocation());
  const double hover = vehicle.hover_thrust();
  for (Index i = 0; i < P.rows(); ++i) {
    const double f = P(i, 0) * hover;
    if (!(f > min_thrust && f < max_thrust)) {
      std::ostringstream os;
      os << "the hover thrust m g = " << hover << " N needs " << f << " N on rotor " << i
         << ", outside the per-rotor limits [" << min_thrust << ", " << max_thrust << "] N";
      return os.str();
    }
  }
  return {};
}

std::vector<Rotor> symmetric_rotor_layout(int arms, double arm_length, double first_arm_angle,
                                          double first_spin) {
  std::vector<Rotor> rotors;
  if (arms <= 0) return rotors;
  rotors.reserve(static_cast<std::size_t>(arms));
  for (int i = 0; i < arms; ++i) {
    const double angle = first_arm_angle + 2.0 * kPi * i / arms;
    Rotor r;
    r.position = Vec3(arm_length * std::cos(angle), arm_length * std::sin(angle), 0.0);
    // Alternating spins cancel the drag reactions at equal thrust.
    r.spin = (i % 2 == 0) ? first_spin : -first_spin;
    rotors.push_back(r);
  }
  return rotors;
}

ActuatorConfig default_actuators(const VehicleParams& vehicle) {
  const double weight_ratio = vehicle.hover_thrust() / (kReferenceMass * kReferenceGravity);
  ActuatorConfig a;
  a.rotors = symmetric_rotor_layout(6, kReferenceArmLength, kPi / 6.0);
  a.min_thrust = kReferenceMinThrust * weight_ratio;
  a.max_thrust = kReferenceMaxThrust * weight_ratio;
  a.yaw_moment_coefficient = kReferenceYawCoefficient;
  return a;
}

}  // namespace epc::compiler
