#include "epc/dynamics/vehicle.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace epc {

std::string VehicleParams::validate() const {
  if (!std::isfinite(mass) || !(mass > 0.0)) {
    return "VehicleParams.mass must be a finite value > 0 [kg]";
  }
  if (!std::isfinite(gravity) || !(gravity > 0.0)) {
    return "VehicleParams.gravity must be a finite value > 0 [m/s^2] (magnitude; it acts along "
           "-z of the world frame)";
  }
  if (!inertia.allFinite()) {
    return "VehicleParams.inertia must be a finite symmetric positive definite 3x3 matrix "
           "[kg m^2]; it has a non-finite entry";
  }
  const double scale = inertia.cwiseAbs().maxCoeff();
  if ((inertia - inertia.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) {
    return "VehicleParams.inertia must be a finite symmetric positive definite 3x3 matrix "
           "[kg m^2]; it is not symmetric";
  }
  // A Cholesky factorization exists exactly for symmetric positive definite matrices (LLT reads
  // one triangle only, hence the symmetry test above).
  const Eigen::LLT<Mat3> llt(inertia);
  if (llt.info() != Eigen::Success) {
    return "VehicleParams.inertia must be a finite symmetric positive definite 3x3 matrix "
           "[kg m^2]; it is not positive definite";
  }
  return std::string();
}

}  // namespace epc
