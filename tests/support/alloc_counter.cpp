#include "support/alloc_counter.hpp"

#include <atomic>
#include <cstdlib>

namespace {
std::atomic<bool> g_armed{false};
std::atomic<std::size_t> g_count{0};
inline void count() {
  if (g_armed.load(std::memory_order_relaxed)) g_count.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

namespace epc::test {
void arm_allocation_counter() {
  g_count.store(0);
  g_armed.store(true);
}
std::size_t disarm_allocation_counter() {
  g_armed.store(false);
  return g_count.load();
}
#if defined(EPC_SANITIZED)
bool allocation_counter_available() {
  return false;
}
#else
bool allocation_counter_available() {
  return true;
}
#endif
}  // namespace epc::test

#if !defined(EPC_SANITIZED)
// glibc exports its allocator under these names; defining malloc & co. in the test
// executable interposes them for the whole process (libstdc++'s operator new included).
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t size) {
  count();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  count();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  count();
  return __libc_realloc(p, size);
}
void* memalign(std::size_t align, std::size_t size) {
  count();
  return __libc_memalign(align, size);
}
void* aligned_alloc(std::size_t align, std::size_t size) {
  count();
  return __libc_memalign(align, size);
}
int posix_memalign(void** out, std::size_t align, std::size_t size) {
  count();
  void* p = __libc_memalign(align, size);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#endif
