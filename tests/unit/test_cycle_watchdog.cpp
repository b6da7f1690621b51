// The service manager's watchdog is fed only while the cycle runs at its rate (not merely when
// its counter moved), without an overrun streak, and not after it ended.
#include <gtest/gtest.h>

#include <cmath>

#include "cablecue/daemon/cycle_watchdog.hpp"

namespace cablecue::daemon {
namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kPeriod = 50 * kMs;
constexpr std::int64_t kWatchdog = 2000 * kMs;  // fed every second

struct Clock {
  CycleWatchdog dog{kWatchdog, kPeriod, 3};
  std::int64_t now = 0;
  std::uint64_t cycles = 0;
  int fed = 0;
  /// `seconds` of 10 ms polls while the cycle completes `rate` of its cycles.
  void run(double seconds, double rate, std::uint64_t streak = 0, bool ended = false) {
    const auto polls = static_cast<int>(std::lround(seconds * 100));
    double owed = 0.0;
    for (int i = 0; i < polls; ++i) {
      now += 10 * kMs;
      owed += rate * 10.0 / 50.0;
      while (owed >= 1.0) {
        ++cycles;
        owed -= 1.0;
      }
      if (dog.poll(now, cycles, streak, ended)) ++fed;
    }
  }
};

TEST(CycleWatchdog, FedOncePerHalfPeriodWhileTheCycleRunsAtItsRate) {
  Clock c;
  c.run(10.0, 1.0);
  EXPECT_EQ(c.fed, 9);  // the first second opens the first window
  EXPECT_EQ(c.dog.missed(), 0u);
}

TEST(CycleWatchdog, NotFedWhenTheCycleOnlyCreeps) {
  Clock c;
  c.run(1.01, 1.0);  // the first window closed at its rate
  c.fed = 0;
  c.run(10.0, 0.1);  // the counter moves, 2 cycles a second instead of 20
  EXPECT_EQ(c.fed, 0);
  EXPECT_EQ(c.dog.missed(), 10u);
  c.run(3.0, 1.0);  // back at its rate: fed again
  EXPECT_GE(c.fed, 2);
}

TEST(CycleWatchdog, NotFedInAnOverrunStreakNorAfterTheCycleEnded) {
  Clock streak;
  streak.run(1.01, 1.0);
  streak.fed = 0;
  streak.run(5.0, 1.0, 3);
  EXPECT_EQ(streak.fed, 0);
  streak.run(2.0, 1.0, 2);  // below daemon.safety.overrun_cycles: healthy
  EXPECT_GE(streak.fed, 1);

  Clock ended;
  ended.run(1.01, 1.0);
  ended.fed = 0;
  ended.run(5.0, 1.0, 0, true);
  EXPECT_EQ(ended.fed, 0);
}

TEST(CycleWatchdog, AStoppedCycleIsNeverFed) {
  Clock c;
  c.run(1.01, 1.0);  // the first window closed at its rate
  c.fed = 0;
  c.run(5.0, 0.0);
  EXPECT_EQ(c.fed, 0);
}

}  // namespace
}  // namespace cablecue::daemon
