#pragma once
// The one parallel loop of the compiler: independent items on worker threads, each worker
// with its own index (for per-worker state), the first exception rethrown on the caller's
// thread after every worker has stopped. The caller keeps results in per-item slots and
// combines them in item order, which is what makes the results independent of `threads`.
#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace epc::compiler {

/// Calls fn(item, worker) for every item in [0, n) on min(threads, n) workers (>= 1; one
/// runs on the calling thread). With `cancel`, workers stop taking items once it is set.
template <class F>
void parallel_for(int n, int threads, F&& fn, const std::atomic<bool>* cancel = nullptr) {
  const int workers = std::max(1, std::min(threads, n));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(workers));
  std::atomic<int> next{0};
  auto work = [&](int w) {
    try {
      for (int i; (i = next.fetch_add(1)) < n;) {
        if (cancel && cancel->load()) return;
        fn(i, w);
      }
    } catch (...) {
      errors[static_cast<std::size_t>(w)] = std::current_exception();
    }
  };
  if (workers == 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
    work(0);
    for (std::thread& t : pool) t.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace epc::compiler
