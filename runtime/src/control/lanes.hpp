#pragma once
// Two doubles per operation for the query's small kernels (ParametricQp, the compact check,
// the stacking of the parameters). On GCC and Clang a vector extension type that maps to one
// SSE2 (or NEON) register; elsewhere a plain pair. Every operation is elementwise IEEE
// arithmetic, so a lane computes bitwise what the scalar code it replaces computed: the kernels
// keep each value's operations and their order, and only do two of them at once.
#include <cstring>

namespace epc {
namespace lanes {

#if defined(__GNUC__) || defined(__clang__)
typedef double Lane2 __attribute__((vector_size(16)));
#else
struct Lane2 {
  double v[2];
  double operator[](int i) const { return v[i]; }
  double& operator[](int i) { return v[i]; }
};
inline Lane2 operator+(Lane2 a, Lane2 b) {
  return Lane2{{a.v[0] + b.v[0], a.v[1] + b.v[1]}};
}
inline Lane2 operator-(Lane2 a, Lane2 b) {
  return Lane2{{a.v[0] - b.v[0], a.v[1] - b.v[1]}};
}
inline Lane2 operator*(Lane2 a, Lane2 b) {
  return Lane2{{a.v[0] * b.v[0], a.v[1] * b.v[1]}};
}
inline Lane2& operator+=(Lane2& a, Lane2 b) {
  return a = a + b;
}
inline Lane2& operator-=(Lane2& a, Lane2 b) {
  return a = a - b;
}
#endif

inline Lane2 load2(const double* p) {
  Lane2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store2(double* p, Lane2 v) {
  std::memcpy(p, &v, sizeof v);
}
inline Lane2 splat2(double x) {
  Lane2 v;
  v[0] = x;
  v[1] = x;
  return v;
}
/// std::min(x, m) in each lane, to the bit: m < x ? m : x.
inline Lane2 min2(Lane2 x, Lane2 m) {
#if defined(__GNUC__) && !defined(__clang__)
  return m < x ? m : x;
#else
  Lane2 r;
  r[0] = m[0] < x[0] ? m[0] : x[0];
  r[1] = m[1] < x[1] ? m[1] : x[1];
  return r;
#endif
}

}  // namespace lanes
}  // namespace epc
