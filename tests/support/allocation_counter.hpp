#pragma once
/// @file
/// Counts heap allocations made by the current thread inside a scope. Every allocation of the
/// C library's allocator is seen, not only `operator new`: Eigen, the C++ library and SUNDIALS
/// allocate through malloc/calloc/realloc/posix_memalign. In a plain build the test program
/// defines the malloc family itself (glibc's documented way to replace the allocator) and
/// forwards to glibc's own; under ASan/TSan, whose runtimes own malloc, the sanitizer's allocation
/// hook counts instead. Used to prove the real-time path allocates nothing after set-up.

#include <cstddef>

namespace cablecue::testing {

/// Allocations by this thread since the counter was created.
class AllocationCounter {
 public:
  AllocationCounter();
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  std::size_t count() const;

 private:
  std::size_t start_;
};

/// Inside this scope the thread's allocations are not counted: for test doubles that run on the
/// thread under test but stand for another process (the emulated drives behind a fake bus).
class AllocationPause {
 public:
  AllocationPause();
  ~AllocationPause();
  AllocationPause(const AllocationPause&) = delete;
  AllocationPause& operator=(const AllocationPause&) = delete;

 private:
  int saved_;
};

/// Allocations this thread has made since it started, counted or not (to check the hook is live).
std::size_t allocations_seen();

}  // namespace cablecue::testing
