#include "cablecue/daemon/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <cerrno>
#include <cstring>

#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {

namespace {

// Touches `bytes` of stack so the pages are mapped (and locked) before the loop.
__attribute__((noinline)) void touch_stack(int kib) {
  constexpr int kChunk = 4096;
  volatile unsigned char page[kChunk];
  for (int i = 0; i < kChunk; i += 64) page[i] = static_cast<unsigned char>(i);
  if (kib > 4) touch_stack(kib - 4);
  (void)page[0];
}

}  // namespace

void sleep_until_ns(std::int64_t t_ns) {
  const timespec ts = platform::to_timespec(t_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

RealtimeSetup prepare_realtime_thread(const RealtimeSettings& s) {
  RealtimeSetup r;
  std::string notes;
#ifdef CABLECUE_SANITIZED
  if (s.lock_memory) notes += "memory not locked in a sanitizer build (shadow memory); ";
  const bool lock = false;
#else
  const bool lock = s.lock_memory;
#endif
  if (lock) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.memory_locked = true;
    } else {
      notes += std::string("mlockall failed: ") + std::strerror(errno) + "; ";
    }
  }
  if (s.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(s.cpu, &set);
    if (pthread_setaffinity_np(pthread_self(), sizeof set, &set) != 0)
      notes += "CPU affinity " + std::to_string(s.cpu) + " refused; ";
  }
  sched_param param{};
  param.sched_priority = s.priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  int policy = SCHED_OTHER;
  sched_param got{};
  pthread_getschedparam(pthread_self(), &policy, &got);
  r.realtime = err == 0 && policy == SCHED_FIFO && got.sched_priority == s.priority;
  if (!r.realtime) {
    notes += "SCHED_FIFO priority " + std::to_string(s.priority) + " did not take effect (" +
             (err ? std::strerror(err) : "policy differs") +
             "): grant CAP_SYS_NICE / LimitRTPRIO, or set daemon.realtime.allow_non_realtime";
  }
  touch_stack(s.stack_prefault_kib);
  r.ok = r.realtime || s.allow_non_realtime;
  if ((!r.memory_locked && s.lock_memory) && !s.allow_non_realtime) r.ok = false;
  r.message =
      notes.empty() ? "SCHED_FIFO " + std::to_string(s.priority) + ", memory locked" : notes;
  return r;
}

void LatencyHistogram::record(std::int64_t ns) {
  if (ns < 0) ns = 0;
  const std::int64_t us = ns / 1000;
  ++bins_[static_cast<std::size_t>(us < kBins ? us : kBins)];
  if (count_ == 0 || ns < min_ns_) min_ns_ = ns;
  if (ns > max_ns_) max_ns_ = ns;
  sum_ns_ += ns;
  ++count_;
}

void LatencyHistogram::reset() {
  *this = LatencyHistogram{};
}

double LatencyHistogram::mean_us() const {
  return count_ ? static_cast<double>(sum_ns_) * 1e-3 / static_cast<double>(count_) : 0.0;
}

double LatencyHistogram::percentile_us(double p) const {
  if (count_ == 0) return 0.0;
  const auto target = static_cast<std::uint64_t>(p * static_cast<double>(count_ - 1)) + 1;
  std::uint64_t seen = 0;
  for (int i = 0; i <= kBins; ++i) {
    seen += bins_[static_cast<std::size_t>(i)];
    if (seen >= target) return i < kBins ? static_cast<double>(i + 1) : max_us();
  }
  return max_us();
}

}  // namespace cablecue::daemon
