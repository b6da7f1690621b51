#pragma once
/// @file
/// Settings of the daemon's cycle thread (config key `daemon.realtime`): scheduling, CPU
/// affinity, memory locking and stack pre-faulting. The daemon applies them
/// (daemon/realtime.hpp); they live in the config layer so that the loader depends on nothing
/// of the daemon.

namespace cablecue::config {

struct RealtimeSettings {
  int priority = 80;                ///< SCHED_FIFO priority, 1 … 99
  int cpu = -1;                     ///< CPU to pin the cycle thread to, −1: none
  bool allow_non_realtime = false;  ///< run degraded (SCHED_OTHER) when FIFO is refused
  bool lock_memory = true;          ///< mlockall(MCL_CURRENT | MCL_FUTURE)
  int stack_prefault_kib = 512;     ///< stack touched before the loop starts
};

}  // namespace cablecue::config
