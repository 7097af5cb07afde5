#pragma once
// The counter-based random streams of the compiler (splitmix64): flight i of a set draws from
// mix_stream(seed, i), so every flight's noise, start offsets and kicks are a pure function of
// the seed and its index, whatever the threads, shards or ranks that fly it. A utility of the
// lowest compiler layer: the simulator, the exploration, the replays and the CLI use it.
#include <cstdint>

namespace epc::compiler {

/// splitmix64: the stream of the i-th flight from the build seed.
std::uint64_t mix_stream(std::uint64_t seed, std::uint64_t i);
/// The seed whose streams 0, 1, 2, ... are `seed`'s streams first, first + 1, ...:
/// mix_stream(stream_offset(seed, first), k) == mix_stream(seed, first + k), so a slice of a
/// set flies as it would within the whole set.
std::uint64_t stream_offset(std::uint64_t seed, std::uint64_t first);
/// Uniform in [0, 1) from a splitmix64 state (advances it). Bitwise reproducible.
double uniform01(std::uint64_t& state);

}  // namespace epc::compiler
