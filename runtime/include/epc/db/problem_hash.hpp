#pragma once
// A content hash of everything a compiled database depends on: the model name, the
// vehicle, the MPC problem and the fallback. Two configs that produce the same hash
// produce the same controllers; a database is only valid for the hash it was built
// with. 64-bit FNV-1a over a fixed, documented serialization (schema/README.md).
#include <cstdint>
#include <string>

#include "epc/db/database_data.hpp"

namespace epc {

std::uint64_t problem_hash(const std::string& model, const VehicleParams& vehicle,
                           const MpcProblem& problem, const FallbackSpec& fallback);
inline std::uint64_t problem_hash(const DatabaseData& d) {
  return problem_hash(d.model, d.vehicle, d.problem, d.fallback);
}
/// 16 lower-case hex digits.
std::string hash_hex(std::uint64_t h);

/// Incremental FNV-1a 64, also used for per-dataset digests.
class Fnv1a64 {
 public:
  void bytes(const void* data, std::size_t n);
  void i64(std::int64_t v) { bytes(&v, sizeof v); }
  void f64(double v) { bytes(&v, sizeof v); }
  void str(const std::string& s) {
    i64(static_cast<std::int64_t>(s.size()));
    bytes(s.data(), s.size());
  }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 14695981039346656037ull;
};

}  // namespace epc
