// Real-time plumbing: constant-memory latency histograms and SCHED_FIFO set-up verified.
#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>

#include <memory>
#include <thread>

#include "cablecue/daemon/realtime.hpp"

namespace cablecue::daemon {
namespace {

TEST(LatencyHistogram, MeanMaxAndPercentiles) {
  auto h = std::make_unique<LatencyHistogram>();
  for (int i = 1; i <= 1000; ++i) h->record(static_cast<std::int64_t>(i) * 1000);  // 1 … 1000 µs
  EXPECT_EQ(h->count(), 1000u);
  EXPECT_NEAR(h->mean_us(), 500.5, 1e-9);
  EXPECT_DOUBLE_EQ(h->max_us(), 1000.0);
  EXPECT_DOUBLE_EQ(h->min_us(), 1.0);
  EXPECT_NEAR(h->percentile_us(0.5), 501.0, 1.0);
  EXPECT_NEAR(h->percentile_us(0.99), 991.0, 1.0);
  h->record(50'000'000);  // beyond the last bin: overflow keeps the true max
  EXPECT_DOUBLE_EQ(h->percentile_us(1.0), 50'000.0);
  h->reset();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_DOUBLE_EQ(h->percentile_us(0.99), 0.0);
}

TEST(Realtime, FifoIsVerifiedOrRefusedLoudly) {
  // Run on a fresh thread so the test process keeps its own policy.
  RealtimeSetup strict, lenient;
  int policy_after = -1;
  std::thread t([&] {
    RealtimeSettings s;
    s.priority = 10;
    s.lock_memory = false;
    s.stack_prefault_kib = 64;
    strict = prepare_realtime_thread(s);
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy_after, &p);
  });
  t.join();
  // Either FIFO took effect and was verified, or the set-up says why and refuses to run.
  EXPECT_EQ(strict.ok, strict.realtime);
  EXPECT_EQ(strict.realtime, policy_after == SCHED_FIFO);
  if (!strict.realtime) {
    EXPECT_NE(strict.message.find("SCHED_FIFO"), std::string::npos);
  }

  std::thread u([&] {
    RealtimeSettings s;
    s.priority = 200;  // invalid: never takes effect
    s.lock_memory = false;
    s.allow_non_realtime = true;
    s.stack_prefault_kib = 64;
    lenient = prepare_realtime_thread(s);
  });
  u.join();
  EXPECT_FALSE(lenient.realtime);
  EXPECT_TRUE(lenient.ok);  // degraded run allowed by the setting
  EXPECT_NE(lenient.message.find("did not take effect"), std::string::npos);
}

TEST(Realtime, SleepUntilIsAbsolute) {
  const std::int64_t t0 = monotonic_ns();
  sleep_until_ns(t0 + 2'000'000);
  const std::int64_t t1 = monotonic_ns();
  EXPECT_GE(t1 - t0, 2'000'000);
  sleep_until_ns(t0);  // in the past: returns at once
  EXPECT_LT(monotonic_ns() - t1, 1'000'000'000);
}

}  // namespace
}  // namespace cablecue::daemon
