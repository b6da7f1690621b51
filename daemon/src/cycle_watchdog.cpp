#include "cablecue/daemon/cycle_watchdog.hpp"

#include <algorithm>

namespace cablecue::daemon {

CycleWatchdog::CycleWatchdog(std::int64_t watchdog_ns, std::int64_t period_ns,
                             std::uint64_t overrun_cycles)
    : interval_ns_(std::max<std::int64_t>(watchdog_ns / 2, 1)),
      period_ns_(std::max<std::int64_t>(period_ns, 1)),
      overrun_cycles_(std::max<std::uint64_t>(overrun_cycles, 1)) {}

bool CycleWatchdog::poll(std::int64_t now_ns, std::uint64_t cycles, std::uint64_t overrun_streak,
                         bool ended) {
  if (!started_) {
    started_ = true;
    window_start_ns_ = now_ns;
    window_start_cycles_ = cycles;
    return false;
  }
  const std::int64_t elapsed = now_ns - window_start_ns_;
  if (elapsed < interval_ns_) return false;
  const std::uint64_t done = cycles - window_start_cycles_;
  const auto expected = static_cast<std::uint64_t>(elapsed / period_ns_);
  const bool healthy = !ended && overrun_streak < overrun_cycles_ && 2 * done >= expected &&
                       done > 0;
  window_start_ns_ = now_ns;
  window_start_cycles_ = cycles;
  if (!healthy) ++missed_;
  return healthy;
}

}  // namespace cablecue::daemon
