#pragma once
// Case counts of the randomized tests. The sanitizer builds run the same tests for memory and
// undefined-behaviour errors, not for statistics, and the reference solver (Ipopt) is an
// order of magnitude slower under their allocator: they run an eighth of the cases, drawn
// from the same seeded stream.
#include <algorithm>

namespace epc::test {

constexpr int trials(int full) {
#if defined(EPC_SANITIZED)
  return std::max(1, full / 8);
#else
  return full;
#endif
}

}  // namespace epc::test
