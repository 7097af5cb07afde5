#pragma once
// Counts heap allocations made while armed. The test binaries interpose the C
// allocation functions (alloc_counter.cpp): operator new and Eigen's aligned_malloc
// both end in malloc, so any allocation on a path that must not allocate is seen,
// whichever library makes it. Under a sanitizer the sanitizer owns malloc, so the
// counter is unavailable there and the tests that need it skip; the plain build
// runs them.
#include <cstddef>

namespace epc::test {

/// False in sanitizer builds, where malloc cannot be interposed.
bool allocation_counter_available();
void arm_allocation_counter();
/// Stops counting and returns the number of allocations seen since arming.
std::size_t disarm_allocation_counter();

/// RAII helper: counts allocations in its scope.
class AllocationCounter {
 public:
  AllocationCounter() { arm_allocation_counter(); }
  ~AllocationCounter() {
    if (!stopped_) disarm_allocation_counter();
  }
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  std::size_t stop() {
    stopped_ = true;
    return disarm_allocation_counter();
  }

 private:
  bool stopped_ = false;
};

}  // namespace epc::test

#define EPC_REQUIRE_ALLOCATION_COUNTER()                                                    \
  do {                                                                                      \
    if (!::epc::test::allocation_counter_available())                                       \
      GTEST_SKIP() << "allocation counting needs the non-sanitized build (malloc is owned " \
                      "by the sanitizer here)";                                             \
  } while (0)
