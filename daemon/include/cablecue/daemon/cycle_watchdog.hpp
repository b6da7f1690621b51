#pragma once
/// @file
/// When the service manager's watchdog (systemd WatchdogSec, WATCHDOG=1) is fed: only while the
/// control cycle is healthy, i.e. it runs at its rate, is not in a streak of overruns and has
/// not ended — not merely because its cycle counter moved once. The daemon asks this from a thread
/// of its own that does nothing else (no logging, no locks shared with the logger), so a
/// blocked journal cannot starve the watchdog, and a stalled cycle cannot feed it.

#include <cstdint>

namespace cablecue::daemon {

class CycleWatchdog {
 public:
  /// `watchdog_ns`: the service manager's timeout (fed every half of it); `period_ns`: the
  /// cycle's period; `overrun_cycles`: the overrun streak that is a fault (daemon.safety).
  CycleWatchdog(std::int64_t watchdog_ns, std::int64_t period_ns, std::uint64_t overrun_cycles);

  /// At `now_ns` (CLOCK_MONOTONIC), with the cycles completed so far, the current overrun streak
  /// and whether the cycle ended: true when WATCHDOG=1 is to be sent now. Every half watchdog
  /// period a window closes; it feeds the watchdog when at least half the cycles the window's
  /// length gives were completed in it, the streak is below `overrun_cycles` and the cycle runs.
  bool poll(std::int64_t now_ns, std::uint64_t cycles, std::uint64_t overrun_streak, bool ended);

  /// Windows that closed unhealthy (not fed).
  std::uint64_t missed() const { return missed_; }

 private:
  std::int64_t interval_ns_;
  std::int64_t period_ns_;
  std::uint64_t overrun_cycles_;
  bool started_ = false;
  std::int64_t window_start_ns_ = 0;
  std::uint64_t window_start_cycles_ = 0;
  std::uint64_t missed_ = 0;
};

}  // namespace cablecue::daemon
