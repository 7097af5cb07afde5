#pragma once
// A thread-safe queue of fixed capacity for the events a planner sends the motion manager and
// the answers it gets back (report chapter 5, fig. 5.1: planners talk to the motion manager
// through events). Storage is a ring of N elements inside the object: push and pop allocate
// nothing, and a full queue refuses the push (the caller knows at once) instead of growing or
// overwriting. A mutex guards the ring; it is held for one copy, so the control tick never
// waits for more than one element's copy.
#include <array>
#include <cstddef>
#include <mutex>

namespace epc::flight {

template <class T, std::size_t N>
class BoundedQueue {
  static_assert(N > 0, "a queue needs room for one element");

 public:
  /// False (and nothing queued) when the queue is full.
  bool push(const T& value) noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    if (count_ == N) return false;
    ring_[(head_ + count_) % N] = value;
    ++count_;
    return true;
  }
  /// False when the queue is empty; else the oldest element, removed.
  bool pop(T& out) noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    if (count_ == 0) return false;
    out = ring_[head_];
    head_ = (head_ + 1) % N;
    --count_;
    return true;
  }
  std::size_t size() const noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
  }
  static constexpr std::size_t capacity() { return N; }

 private:
  mutable std::mutex mutex_;
  std::array<T, N> ring_{};
  std::size_t head_ = 0, count_ = 0;
};

}  // namespace epc::flight
