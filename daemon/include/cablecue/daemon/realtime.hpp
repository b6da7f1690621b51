#pragma once
/// @file
/// Real-time plumbing of the cycle thread (docs/architecture.md): SCHED_FIFO on the calling thread
/// only, verified; memory locked; stack pre-faulted; absolute sleeps on CLOCK_MONOTONIC; and
/// statistics kept in constant memory (histograms with fixed bins, no allocation per sample).

#include <array>
#include <cstdint>
#include <string>

#include "cablecue/config/realtime_settings.hpp"
#include "cablecue/platform/clock.hpp"

namespace cablecue::daemon {

using config::RealtimeSettings;

/// Result of preparing the calling thread.
struct RealtimeSetup {
  bool ok = false;        ///< false: the daemon must not run (message says why)
  bool realtime = false;  ///< SCHED_FIFO verified on this thread
  bool memory_locked = false;
  std::string message;  ///< what happened, for the log
};

/// Applies the settings to the calling thread and verifies them with pthread_getschedparam.
/// Not real-time itself (call before the loop).
RealtimeSetup prepare_realtime_thread(const RealtimeSettings& settings);

/// Monotonic time and the calling thread's CPU time, ns: the program's one clock helper.
using platform::monotonic_ns;
using platform::thread_cpu_ns;
/// Sleeps until the absolute CLOCK_MONOTONIC time `t_ns` (restarts on EINTR).
void sleep_until_ns(std::int64_t t_ns);

/// Latency histogram in constant memory: 1 µs bins up to `kBins` µs, one overflow bin.
class LatencyHistogram {
 public:
  static constexpr int kBins = 20000;  ///< 20 ms

  void record(std::int64_t ns);
  void reset();
  std::uint64_t count() const { return count_; }
  double mean_us() const;
  double max_us() const { return static_cast<double>(max_ns_) * 1e-3; }
  double min_us() const { return count_ ? static_cast<double>(min_ns_) * 1e-3 : 0.0; }
  /// p in [0, 1]; the upper edge of the bin holding that quantile (µs).
  double percentile_us(double p) const;

 private:
  std::array<std::uint32_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  std::int64_t sum_ns_ = 0;
  std::int64_t max_ns_ = 0;
  std::int64_t min_ns_ = 0;
};

/// Statistics of the cycle, updated by the cycle thread only.
struct CycleStatistics {
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;  ///< cycle work ended after the next release time
  std::uint64_t consecutive_overruns = 0;
  std::uint64_t missed_releases = 0;  ///< whole periods skipped after an overrun
  LatencyHistogram wakeup_latency;    ///< actual wake-up − release time
  LatencyHistogram period_jitter;     ///< |time between consecutive wake-ups − period|
  LatencyHistogram execution;         ///< wall time of the cycle's work
  LatencyHistogram feedback_latency;  ///< sensor data complete → setpoints sent
  LatencyHistogram preparation_cpu;   ///< thread CPU time of the RTI preparation
  LatencyHistogram feedback_cpu;      ///< thread CPU time of the RTI feedback
};

}  // namespace cablecue::daemon
