#pragma once
// The committed problems (datasets/problems/) for the hexarotor, as the compiler builds them
// from their configs: tests and benchmarks use the problems the tools fly, not copies of them.
// And the random problems of the QP solver tests: the matrices their generators draw from.
#include <Eigen/QR>
#include <cmath>
#include <random>
#include <string>

#include "epc/compiler/config.hpp"
#include "epc/mpc/problem.hpp"

namespace epc::test {

/// datasets/problems/<name>.yaml for datasets/vehicles/hexarotor.yaml. Throws on a bad file.
inline MpcProblem committed_problem(const std::string& name) {
  const compiler::VehicleConfig v =
      compiler::load_vehicle_config(EPC_SOURCE_DIR "/datasets/vehicles/hexarotor.yaml");
  return compiler::database_data(v, compiler::load_problem_config(
                                        EPC_SOURCE_DIR "/datasets/problems/" + name + ".yaml"))
      .problem;
}

/// A rows x cols matrix of standard normal draws, column by column.
inline Mat randn(std::mt19937& rng, int rows, int cols) {
  std::normal_distribution<double> nd(0.0, 1.0);
  Mat a(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) a(i, j) = nd(rng);
  return a;
}

inline double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

inline int uniform_int(std::mt19937& rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(rng);
}

/// A symmetric positive definite n x n matrix with eigenvalues log-uniform in [1, cond] and
/// random eigenvectors (the Q of a Householder QR of a normal matrix).
inline Mat random_spd(std::mt19937& rng, int n, double cond) {
  const Mat q = Eigen::HouseholderQR<Mat>(randn(rng, n, n)).householderQ();
  Vec eig(n);
  for (int i = 0; i < n; ++i) eig[i] = std::pow(cond, uniform(rng, 0.0, 1.0));
  Mat h = q * eig.asDiagonal() * q.transpose();
  return 0.5 * (h + h.transpose());
}

}  // namespace epc::test
