#pragma once
/// @file
/// A CAN bus between processes that needs no kernel CAN: 16-byte `struct can_frame` records over
/// Unix SEQPACKET sockets. One process (the drive emulator) is the hub: it listens on a path,
/// forwards every frame from a client to all other clients, and is itself an endpoint. A link
/// has no CAN controller: no error frames, never bus-off; it is down when the peer hangs up
/// (until `reconnect`) or while sends keep failing (until one succeeds, `account_send`).

#include <array>
#include <string>

#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/socketcan_bus.hpp"  // OpenStatus

namespace cablecue::drivers {

/// Client endpoint of a unix link (e.g. the daemon). When the hub goes away the bus is down;
/// `reconnect` may be called from a non-real-time context.
class UnixLinkBus final : public CanBus {
 public:
  UnixLinkBus() = default;
  ~UnixLinkBus() override;

  OpenStatus open(const std::string& path, std::uint32_t down_after = 20);
  OpenStatus reconnect() { return open(path_, down_after_); }
  void close();

  SendResult send(const CanFrame& frame) override;
  std::size_t receive(std::int64_t deadline_ns, std::span<CanFrame> out) override;
  /// Nothing is queued in user space; see SocketCanBus::flush_pending.
  void flush_pending() override {}
  BusState state() const override { return state_; }
  const BusStatistics& statistics() const override { return stats_; }
  std::int64_t now_ns() const override { return monotonic_ns(); }

 private:
  int fd_ = -1;
  std::string path_;
  std::uint32_t down_after_ = 20;
  BusState state_ = BusState::kDown;
  BusStatistics stats_;
};

/// The hub side: listens on a path and is the bus. Its own endpoint sends to all clients; its
/// `receive` also accepts new clients and forwards frames between them.
class UnixLinkHub final : public CanBus {
 public:
  static constexpr std::size_t kMaxClients = 16;

  UnixLinkHub() = default;
  ~UnixLinkHub() override;

  /// Creates the listening socket (replacing a stale socket file at `path`).
  OpenStatus open(const std::string& path);
  void close();
  std::size_t clients() const;

  SendResult send(const CanFrame& frame) override;
  std::size_t receive(std::int64_t deadline_ns, std::span<CanFrame> out) override;
  void flush_pending() override {}
  BusState state() const override { return state_; }
  const BusStatistics& statistics() const override { return stats_; }
  std::int64_t now_ns() const override { return monotonic_ns(); }

 private:
  void accept_clients();
  void drop_client(std::size_t i);
  void forward(std::size_t from, const void* record);

  int listen_fd_ = -1;
  std::string path_;
  std::array<int, kMaxClients> client_fds_{};
  BusState state_ = BusState::kDown;
  BusStatistics stats_;
};

}  // namespace cablecue::drivers
