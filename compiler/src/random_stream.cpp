#include "epc/compiler/random_stream.hpp"

namespace epc::compiler {

namespace {
constexpr std::uint64_t kGolden = 0x9E3779B97F4A7C15ull;
}  // namespace

std::uint64_t mix_stream(std::uint64_t seed, std::uint64_t i) {
  std::uint64_t z = seed + kGolden * (i + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::uint64_t stream_offset(std::uint64_t seed, std::uint64_t first) {
  return seed + kGolden * first;  // modulo 2^64, as in mix_stream
}

double uniform01(std::uint64_t& state) {
  state = mix_stream(state, 0);
  return static_cast<double>(state >> 11) * 0x1.0p-53;
}

}  // namespace epc::compiler
