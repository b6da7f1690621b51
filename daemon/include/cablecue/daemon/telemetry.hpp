#pragma once
/// @file
/// Telemetry (docs/architecture.md): the cycle thread pushes one fixed-size `TelemetryRecord` per
/// cycle into a lock-free single-producer single-consumer ring (never blocks, overflow counted); a
/// writer thread stores the records in CSV or binary log files, rotated by size and count, mode
/// 0640, and optionally streams them as JSON over UDP (one object per datagram, flat keys, the
/// form PlotJuggler's "UDP server / JSON" source reads; `time_s` is the timestamp field).
///
/// Binary log: a 16-byte header (8 bytes "CCTELEM1", u32 record size, u32 record version), then
/// raw `TelemetryRecord`s in host byte order (little-endian on x86-64); `read_telemetry_binary`
/// reads it back. CSV log: one header line (`telemetry_csv_header()`), one row per record.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "cablecue/config/telemetry_settings.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::daemon {

/// Lock-free ring for one producer thread and one consumer thread. Capacity is fixed at
/// construction (rounded up to a power of two); push and pop never allocate and never block
/// as long as copying a T does not (fixed-size types: telemetry records, CommandRequest).
/// A failed push (ring full) is counted in `dropped()`.
template <class T>
class SpscRing {
  static_assert(std::is_copy_assignable_v<T> && std::is_default_constructible_v<T>);

 public:
  explicit SpscRing(std::size_t capacity) : capacity_(round_up(capacity)), mask_(capacity_ - 1) {
    slots_ = std::make_unique<T[]>(capacity_);
  }

  std::size_t capacity() const { return capacity_; }

  /// Producer: a slot to fill in place, or nullptr (counted as dropped) when full; then commit().
  T* claim() noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head - tail_cache_ >= capacity_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ >= capacity_) {
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return nullptr;
      }
    }
    return &slots_[head & mask_];
  }
  /// Producer: makes the slot returned by the last successful claim() visible.
  void commit() noexcept {
    head_.store(head_.load(std::memory_order_relaxed) + 1, std::memory_order_release);
  }
  /// Producer: copies `value` in; false (and counted) when full.
  bool push(const T& value) noexcept {
    T* slot = claim();
    if (slot == nullptr) return false;
    *slot = value;
    commit();
    return true;
  }

  /// Consumer: the oldest element, false when empty.
  bool pop(T& out) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Any thread: elements waiting (approximate while both sides run).
  std::size_t size() const noexcept {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_acquire);
  }
  /// Any thread: pushes refused because the ring was full.
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  static std::size_t round_up(std::size_t n) {
    std::size_t c = 2;
    while (c < n) c <<= 1;
    return c;
  }

  const std::size_t capacity_;
  const std::size_t mask_;
  std::unique_ptr<T[]> slots_;
  alignas(64) std::atomic<std::size_t> head_{0};  // written by the producer
  std::size_t tail_cache_ = 0;                    // producer's view of tail_
  std::atomic<std::uint64_t> dropped_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};  // written by the consumer
  std::size_t head_cache_ = 0;                    // consumer's view of head_
};

/// One control cycle as the daemon saw it. Trivially copyable, filled by the cycle thread.
/// Units: SI; times of phases in µs. Unused fields stay 0.
struct TelemetryRecord {
  static constexpr std::uint32_t kVersion = 3;

  std::uint64_t cycle = 0;        ///< cycle counter since start
  double time_s = 0.0;            ///< CLOCK_MONOTONIC at the cycle's wake-up, s since start
  std::int32_t daemon_state = 0;  ///< the daemon's state enum
  std::int32_t fault_code = 0;    ///< 0: no fault

  // Cycle statistics.
  double period_us = 0.0;            ///< time since the previous wake-up
  double wakeup_latency_us = 0.0;    ///< wake-up after the programmed instant
  double feedback_latency_us = 0.0;  ///< sensor read → setpoints sent
  double cycle_time_us = 0.0;        ///< wake-up → end of the cycle's work
  std::uint64_t overruns = 0;        ///< total so far
  // Phase times.
  double bus_us = 0.0;          ///< SYNC and TPDO collection
  double estimate_us = 0.0;     ///< state estimation
  double feedback_us = 0.0;     ///< RTI feedback phase
  double send_us = 0.0;         ///< setpoints to the drives
  double preparation_us = 0.0;  ///< RTI preparation phase

  // Reference.
  std::int32_t reference_source = 0;  ///< ReferenceSource
  std::int32_t reference_phase = 0;   ///< ShaperPhase
  std::uint64_t reference_sequence = 0;
  double reference_age_s = 0.0;
  double reference_gain = 0.0;
  std::array<double, kNy> reference{};  ///< ŷ_0 tracked: f (m/s²), ω (rad/s)
  std::array<double, kNy> output{};     ///< y(x̂, u) of the model at the estimate and command
  /// What the rider perceives (the MPC's vestibular models, docs/controller.md) of the reference
  /// and of the platform; 0 when the MPC did not run this cycle.
  std::array<double, kNy> perceived_reference{};
  std::array<double, kNy> perceived_output{};

  // Estimation.
  std::array<double, kNx> estimated_state{};  ///< x̂ = [r, q, v, ω]
  double estimator_residual = 0.0;            ///< m, RMS length residual of the kinematics
  double estimator_rate_residual = 0.0;       ///< m/s, RMS residual of the twist fit
  double estimator_mismatch_max = 0.0;        ///< m, largest encoder position/rate mismatch
  std::uint32_t estimator_faults = 0;         ///< EstimatorFault bits of this cycle
  std::uint32_t reserved_estimator = 0;

  // Forces and setpoints.
  std::array<double, kNu> force_commanded_N{};
  std::array<double, kNu> force_measured_N{};
  std::array<double, kNu> torque_setpoint_Nm{};

  // QP.
  std::int32_t qp_status = 0;  ///< QpStatus
  std::int32_t qp_iterations = 0;
  std::int32_t qp_fallback = 0;  ///< 1 when the shifted previous solution was used
  std::int32_t reserved = 0;
};
static_assert(std::is_trivially_copyable_v<TelemetryRecord>);
static_assert(std::is_standard_layout_v<TelemetryRecord>);

/// Names of the CSV columns (also the JSON keys), in order.
const std::vector<std::string>& telemetry_field_names();
/// "cycle,time_s,..." (no newline).
std::string telemetry_csv_header();
/// One CSV row (no newline) into `buffer`; returns its length, 0 if `buffer` is too small.
/// Shortest round-trip formatting; no allocation.
std::size_t format_telemetry_csv(const TelemetryRecord& record, char* buffer, std::size_t size);
/// The record as a flat JSON object keyed by telemetry_field_names().
nlohmann::json telemetry_json(const TelemetryRecord& record);
/// Reads a binary telemetry log. False with `error` on a bad header or a truncated record.
bool read_telemetry_binary(const std::filesystem::path& path, std::vector<TelemetryRecord>& out,
                           std::string& error);

/// Settings of the telemetry writer (config: `daemon.telemetry`) and their validate().
using config::TelemetryFormat;
using config::TelemetrySettings;
using config::validate;

/// What the writer did (snapshot of relaxed atomics).
struct TelemetryCounters {
  std::uint64_t pushed = 0;    ///< records the cycle thread pushed
  std::uint64_t dropped = 0;   ///< records refused because the ring was full
  std::uint64_t written = 0;   ///< records written to log files
  std::uint64_t streamed = 0;  ///< datagrams sent
  std::uint64_t files_opened = 0;
  std::uint64_t files_deleted = 0;  ///< by the count limit
  std::uint64_t write_errors = 0;   ///< failed opens and writes (records lost)
  std::uint64_t stream_errors = 0;  ///< failed sends
};

/// For the daemon's status reply.
void to_json(nlohmann::json& j, const TelemetryCounters& c);

/// The ring plus the writer thread.
class TelemetryWriter {
 public:
  explicit TelemetryWriter(TelemetrySettings settings);
  ~TelemetryWriter();
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;

  /// Validates the settings, creates the directory (0750) if needed, opens the stream socket
  /// and starts the writer thread. False with `error` on failure (nothing left running).
  bool start(std::string& error);
  /// Writes what is left in the ring, closes the file, joins the thread. Idempotent.
  void stop();
  bool running() const { return thread_.joinable(); }

  /// Cycle thread: copies the record into the ring; false (counted) when the ring is full.
  /// Wait-free, allocation-free; usable before start() (records wait in the ring).
  bool push(const TelemetryRecord& record) noexcept;
  /// Cycle thread: fill a ring slot in place, then commit(); nullptr (counted) when full.
  TelemetryRecord* claim() noexcept { return ring_.claim(); }
  void commit() noexcept;

  TelemetryCounters counters() const noexcept;
  /// Log files this run created and still keeps, oldest first.
  std::vector<std::filesystem::path> files() const;
  const TelemetrySettings& settings() const { return settings_; }

 private:
  void run();
  void drain();
  bool write_record(const TelemetryRecord& record);
  bool open_next_file();
  void close_file();
  void flush();
  void stream(const TelemetryRecord& record);

  TelemetrySettings settings_;
  SpscRing<TelemetryRecord> ring_;
  std::thread thread_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<std::uint64_t> pushed_{0}, written_{0}, streamed_{0}, files_opened_{0},
      files_deleted_{0}, write_errors_{0}, stream_errors_{0};

  // Writer thread.
  int file_fd_ = -1;
  std::uint64_t file_bytes_ = 0;
  int file_index_ = 0;
  std::string run_stamp_;
  std::vector<char> buffer_;
  std::size_t buffered_ = 0;
  std::int64_t last_flush_ns_ = 0;
  int stream_fd_ = -1;
  std::uint64_t records_seen_ = 0;
  mutable std::mutex files_mutex_;
  std::vector<std::filesystem::path> files_;
};

}  // namespace cablecue::daemon
