#pragma once
/// @file
/// The clocks of the program, read in one place: the monotonic clock (cycle release times, bus
/// time stamps, reference ages, idle timeouts, flush intervals) and the calling thread's CPU time
/// (computation time of the controller's phases, free of preemption). Both in integer
/// nanoseconds; clock_gettime on these clocks cannot fail on Linux, is a vDSO call, allocates
/// nothing and takes no lock, so the real-time path may call them.

#include <time.h>

#include <cstdint>

namespace cablecue::platform {

/// `clock`'s current value in ns.
inline std::int64_t clock_ns(clockid_t clock) noexcept {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

/// CLOCK_MONOTONIC, ns.
inline std::int64_t monotonic_ns() noexcept {
  return clock_ns(CLOCK_MONOTONIC);
}

/// CLOCK_THREAD_CPUTIME_ID: CPU time of the calling thread, ns.
inline std::int64_t thread_cpu_ns() noexcept {
  return clock_ns(CLOCK_THREAD_CPUTIME_ID);
}

/// CLOCK_REALTIME, ns: only to relate the kernel's wall-clock time stamps (SO_TIMESTAMP) to the
/// monotonic clock; never to measure intervals.
inline std::int64_t realtime_ns() noexcept {
  return clock_ns(CLOCK_REALTIME);
}

/// `ns` (≥ 0) as a timespec, for the absolute sleeps and poll timeouts of the system calls.
inline timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return ts;
}

}  // namespace cablecue::platform
