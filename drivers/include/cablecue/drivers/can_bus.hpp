#pragma once
/// @file
/// The CAN bus interface the CANopen master and the drive emulator talk through, and the frame
/// type they exchange. Backends: SocketCAN (production, HIL), an in-process fake (unit tests) and a
/// Unix-socket link between processes (hosts without kernel CAN).
///
/// Contract of every backend after `open`: `send` and `receive` never allocate, never throw and
/// never block beyond the deadline given; statistics live in constant memory.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "cablecue/platform/clock.hpp"

namespace cablecue::drivers {

/// One classical CAN frame (at most 8 data bytes).
struct CanFrame {
  static constexpr std::uint8_t kExtended = 0x1;  ///< 29-bit identifier
  static constexpr std::uint8_t kRemote = 0x2;    ///< remote transmission request

  std::uint32_t id = 0;  ///< 11-bit (or 29-bit with kExtended) identifier
  std::uint8_t len = 0;  ///< data length, 0 … 8
  std::uint8_t flags = 0;
  std::array<std::uint8_t, 8> data{};
  /// Reception time on the bus clock (`CanBus::now_ns`), from the kernel's timestamp where the
  /// backend has one. 0 for frames built to be sent.
  std::int64_t timestamp_ns = 0;
};

/// Outcome of `CanBus::send`.
enum class SendResult : std::uint8_t {
  kSent,          ///< handed to the driver/link
  kQueueFull,     ///< transmit queue full (ENOBUFS/EAGAIN); frame dropped, never retried
  kBusDown,       ///< interface down, bus-off, link closed or persistently failing
  kInvalidFrame,  ///< length > 8 or identifier out of range
};

/// Controller/bus state as far as the backend can tell.
enum class BusState : std::uint8_t {
  kActive,        ///< error-active, frames flow
  kErrorWarning,  ///< an error counter passed 96
  kErrorPassive,  ///< an error counter passed 127
  kBusOff,        ///< controller is bus-off, until the restart report (CAN_ERR_RESTARTED)
  kDown,          ///< interface down, link closed, or sends fail persistently
};

/// Printable name of a bus state.
const char* to_string(BusState state);
/// Printable name of a send result.
const char* to_string(SendResult result);

/// Counters of one bus endpoint (monotonic, constant memory).
struct BusStatistics {
  std::uint64_t tx_frames = 0;        ///< frames accepted by `send`
  std::uint64_t tx_queue_full = 0;    ///< ENOBUFS/EAGAIN on send
  std::uint64_t tx_failed = 0;        ///< other send failures (down, invalid)
  std::uint64_t rx_frames = 0;        ///< data frames returned by `receive`
  std::uint64_t rx_error_frames = 0;  ///< error frames decoded
  std::uint64_t rx_dropped = 0;       ///< frames the kernel dropped for this socket (SO_RXQ_OVFL)
  std::uint64_t flushed = 0;          ///< pending frames discarded by `flush_pending`
  std::uint64_t error_warning = 0;    ///< error-warning events
  std::uint64_t error_passive = 0;    ///< error-passive events
  std::uint64_t bus_off = 0;          ///< bus-off events
  std::uint64_t bus_down = 0;         ///< transitions to kDown
  std::uint64_t restarted = 0;        ///< controller restarts / recoveries to kActive
  std::uint64_t controller_problems = 0;  ///< other controller/protocol/transceiver errors
  std::uint64_t lost_arbitration = 0;
  std::uint64_t no_ack = 0;
  std::uint32_t consecutive_send_failures = 0;  ///< resets on a successful send
};

/// Decoded SocketCAN error frame (linux/can/error.h classes).
struct BusErrorInfo {
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool controller = false;  ///< controller problem (see the state flags)
  bool protocol = false;
  bool transceiver = false;
  bool no_ack = false;
  bool bus_off = false;
  bool bus_error = false;
  bool restarted = false;
  bool error_warning = false;  ///< rx or tx warning level reached
  bool error_passive = false;  ///< rx or tx error-passive
  bool back_to_active = false;
  bool rx_overflow = false;  ///< controller rx/tx buffer overflow
};

/// Decodes a raw SocketCAN error frame: `error_class` is can_id & CAN_ERR_MASK, `data` its payload.
BusErrorInfo decode_error_frame(std::uint32_t error_class, const std::array<std::uint8_t, 8>& data);

/// CLOCK_MONOTONIC in nanoseconds: the program's one clock helper.
using platform::monotonic_ns;

/// Abstract CAN endpoint.
class CanBus {
 public:
  virtual ~CanBus() = default;
  CanBus() = default;
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  /// Queues one frame without blocking. A failure is counted; the frame is not retried.
  virtual SendResult send(const CanFrame& frame) = 0;

  /// Waits until at least one frame is available or `deadline_ns` (bus clock) has passed, then
  /// drains queued frames into `out` (at most out.size(); the rest stay queued). Error frames
  /// update the state and statistics and are not returned. Returns the number of frames written.
  virtual std::size_t receive(std::int64_t deadline_ns, std::span<CanFrame> out) = 0;

  /// Discards frames this endpoint still holds for transmission (stale setpoints on stop).
  virtual void flush_pending() = 0;

  /// Current bus state.
  virtual BusState state() const = 0;

  /// Counters since open.
  virtual const BusStatistics& statistics() const = 0;

  /// The clock deadlines and timestamps refer to (CLOCK_MONOTONIC, simulated for the fake bus).
  virtual std::int64_t now_ns() const = 0;
};

/// The bus state after an error report, as the kernel's error frames describe the controller:
/// - CAN_ERR_BUSOFF: bus-off;
/// - bus-off ends only with the restart report (CAN_ERR_RESTARTED), never with a level report
///   and never with a send (see `account_send`);
/// - kDown (the link itself is gone) ends with a restart report, not with a level report;
/// - otherwise the level the controller reports, down as well as up: error-passive, else
///   error-warning, else back to error-active; a report without a level leaves the state.
BusState next_bus_state(BusState state, const BusErrorInfo& info);

/// Bookkeeping shared by the backends: counts a send outcome and derives kDown after
/// `down_after` consecutive failures. A success ends kDown (the link carries frames again) but
/// never bus-off: during bus-off the kernel still accepts frames (they wait while the carrier
/// is down), so a successful send says nothing about the controller.
void account_send(BusStatistics& stats, BusState& state, SendResult result,
                  std::uint32_t down_after);

/// Applies a decoded error frame to the state (`next_bus_state`) and the statistics; a restart
/// also clears the count of consecutive send failures (those of the bus-off).
void account_error(BusStatistics& stats, BusState& state, const BusErrorInfo& info);

}  // namespace cablecue::drivers
