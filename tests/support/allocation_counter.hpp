#pragma once
/// @file
/// Counts heap allocations made by the current thread inside a scope, through a replaced global
/// operator new (tests/support/allocation_counter.cpp). Used to prove the real-time path
/// allocates nothing after set-up.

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

}  // namespace cablecue::testing
