#pragma once
// Common numeric types of the runtime. Storage and compute type are both double:
// a compiled database is only exact if the runtime evaluates it in the precision
// it was built in.
#include <Eigen/Core>

namespace epc {

using Scalar = double;
using Index = Eigen::Index;

using Vec = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
using Mat3 = Eigen::Matrix<Scalar, 3, 3>;

using VecRef = Eigen::Ref<Vec>;
using MatRef = Eigen::Ref<Mat>;
using ConstVecRef = Eigen::Ref<const Vec>;
using ConstMatRef = Eigen::Ref<const Mat>;

inline constexpr double kPi = 3.14159265358979323846;

/// A read-only view of constraint-row indices (an active set). Does not own.
struct IndexSpan {
  const int* data = nullptr;
  int size = 0;
  const int* begin() const { return data; }
  const int* end() const { return data + size; }
  int operator[](int i) const { return data[i]; }
  bool empty() const { return size == 0; }
};

}  // namespace epc
