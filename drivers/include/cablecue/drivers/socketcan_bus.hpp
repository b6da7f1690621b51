#pragma once
/// @file
/// SocketCAN raw-socket backend: the production and HIL path.

#include <span>
#include <string>

#include "cablecue/drivers/can_bus.hpp"

namespace cablecue::drivers {

/// Outcome of opening a bus.
enum class OpenStatus : std::uint8_t {
  kOk,
  kNoSuchInterface,  ///< interface name unknown
  kNotSupported,     ///< kernel has no AF_CAN (or the address family is not allowed)
  kSystemError,      ///< socket/bind/setsockopt failed (see `os_error`)
  kInvalidArgument,  ///< name too long, too many filters, ...
};
const char* to_string(OpenStatus status);

/// Raw CAN socket bound to one interface; non-blocking, error frames on, kernel timestamps,
/// drop counter, receive filter for exactly the ids in use.
class SocketCanBus final : public CanBus {
 public:
  static constexpr std::size_t kMaxFilters = 128;

  SocketCanBus() = default;
  ~SocketCanBus() override;

  /// Opens and binds `interface` and installs a filter accepting exactly `ids` (11-bit, empty =
  /// accept all). `down_after` consecutive failing sends mark the bus down.
  OpenStatus open(const std::string& interface, std::span<const std::uint32_t> ids,
                  std::uint32_t down_after = 20);
  /// Takes over `fd`, an open socket carrying `struct can_frame` records, and closes it with the
  /// bus: a CAN_RAW socket bound elsewhere (its filters and options are the opener's), or in
  /// tests one end of a SOCK_SEQPACKET socket pair whose other end plays the kernel, data and
  /// error frames alike. kInvalidArgument (and `fd` stays the caller's) for a negative `fd` or a
  /// zero `down_after`.
  OpenStatus adopt(int fd, std::uint32_t down_after = 20);
  void close();
  bool is_open() const { return fd_ >= 0; }
  /// errno of the last failing system call during open.
  int os_error() const { return os_error_; }

  SendResult send(const CanFrame& frame) override;
  std::size_t receive(std::int64_t deadline_ns, std::span<CanFrame> out) override;
  /// The raw socket keeps no user-space transmit queue (failed sends are dropped), so there is
  /// nothing of ours to flush; frames already in the kernel's qdisc cannot be recalled.
  void flush_pending() override;
  BusState state() const override { return state_; }
  const BusStatistics& statistics() const override { return stats_; }
  std::int64_t now_ns() const override { return monotonic_ns(); }

 private:
  int fd_ = -1;
  int os_error_ = 0;
  std::uint32_t down_after_ = 20;
  std::uint32_t last_drop_count_ = 0;
  BusState state_ = BusState::kDown;
  BusStatistics stats_;
};

}  // namespace cablecue::drivers
