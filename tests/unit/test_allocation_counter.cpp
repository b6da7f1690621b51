// The allocation counter the real-time tests rely on sees every way of allocating, so that a
// "0 allocations" result means something.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include "../support/allocation_counter.hpp"

namespace cablecue::testing {
namespace {

// Keeps the compiler from removing an allocation whose result is unused.
void* volatile g_sink = nullptr;
void* keep(void* p) {
  g_sink = p;
  return p;
}

TEST(AllocationCounter, SeesTheMallocFamilyAndOperatorNew) {
  const auto counted = [](auto&& allocate) {
    AllocationCounter counter;
    allocate();
    return counter.count();
  };
  EXPECT_EQ(counted([] { std::free(keep(std::malloc(64))); }), 1u);
  EXPECT_EQ(counted([] { std::free(keep(std::calloc(8, 8))); }), 1u);
  EXPECT_EQ(counted([] {
              void* p = std::malloc(16);
              std::free(keep(std::realloc(p, 4096)));
            }),
            2u);
  EXPECT_EQ(counted([] { std::free(keep(std::aligned_alloc(64, 256))); }), 1u);
  EXPECT_EQ(counted([] {
              void* p = nullptr;
              ASSERT_EQ(posix_memalign(&p, 64, 256), 0);
              std::free(keep(p));
            }),
            1u);
  EXPECT_EQ(counted([] { delete static_cast<int*>(keep(new int(3))); }), 1u);
  EXPECT_GE(counted([] {
              Eigen::MatrixXd m = Eigen::MatrixXd::Random(20, 20);  // Eigen's aligned malloc
              keep(m.data());
            }),
            1u);
  EXPECT_GE(counted([] {
              std::string s(200, 'x');
              keep(s.data());
            }),
            1u);
  EXPECT_EQ(counted([] {}), 0u);
}

TEST(AllocationCounter, CountsOnlyItsThreadAndNotWhilePaused) {
  AllocationCounter counter;
  std::thread other([] { std::free(keep(std::malloc(64))); });
  other.join();
  const std::size_t with_thread = counter.count();  // std::thread's own state is this thread's
  {
    AllocationPause pause;
    std::free(keep(std::malloc(64)));
    keep(new int(1));
    delete static_cast<int*>(g_sink);
  }
  EXPECT_EQ(counter.count(), with_thread);
  std::free(keep(std::malloc(64)));
  EXPECT_EQ(counter.count(), with_thread + 1);
}

}  // namespace
}  // namespace cablecue::testing
