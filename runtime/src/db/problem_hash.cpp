#include "epc/db/problem_hash.hpp"

#include <cstdio>

namespace epc {

void Fnv1a64::bytes(const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h_ ^= p[i];
    h_ *= 1099511628211ull;
  }
}

namespace {
void matrix(Fnv1a64& f, const Mat& m) {
  f.i64(m.rows());
  f.i64(m.cols());
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i) f.f64(m(i, j));
}
void vector(Fnv1a64& f, const Vec& v) {
  f.i64(v.size());
  for (Index i = 0; i < v.size(); ++i) f.f64(v(i));
}
}  // namespace

std::uint64_t problem_hash(const std::string& model, const VehicleParams& vehicle,
                           const MpcProblem& p, const FallbackSpec& fallback) {
  Fnv1a64 f;
  f.str("epc.problem.v1");
  f.str(model);
  f.f64(vehicle.mass);
  matrix(f, vehicle.inertia);
  f.f64(vehicle.gravity);
  f.i64(p.nx);
  f.i64(p.nu);
  f.i64(p.N);
  f.f64(p.dt);
  matrix(f, p.A);
  matrix(f, p.B);
  for (int k = 0; k < p.N; ++k) {
    matrix(f, p.Q[static_cast<std::size_t>(k)]);
    matrix(f, p.R[static_cast<std::size_t>(k)]);
    matrix(f, p.Gx[static_cast<std::size_t>(k)]);
    vector(f, p.gx[static_cast<std::size_t>(k)]);
    matrix(f, p.Gu[static_cast<std::size_t>(k)]);
    vector(f, p.gu[static_cast<std::size_t>(k)]);
    for (const auto* rows :
         {&p.state_rows[static_cast<std::size_t>(k)], &p.input_rows[static_cast<std::size_t>(k)]})
      for (const ConstraintRow& r : *rows) {
        f.i64(static_cast<int>(r.side));
        f.i64(r.step);
        f.i64(r.box_index);
        f.i64(r.box_sign);
      }
  }
  f.i64(fallback.horizon);
  f.f64(fallback.slack_weight);
  f.i64(fallback.max_iterations);
  return f.value();
}

std::string hash_hex(std::uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace epc
