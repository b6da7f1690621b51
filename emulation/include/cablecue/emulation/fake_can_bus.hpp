#pragma once
/// @file
/// In-process fake CAN network for unit tests: any number of endpoints, a simulated clock
/// (discrete events, so tests are deterministic and take no wall time), and injectable frame
/// loss, delay, full transmit queues and controller error states up to bus-off.
///
/// Bus-off is modelled as Linux shows it to a raw CAN socket, so that the code under test meets
/// the same sequence as on a real interface:
/// - the controller's state changes reach the endpoint as error reports (the kernel's error
///   frames, linux/can/error.h classes) queued with the received frames; the endpoint's `state()`
///   follows them when it next receives (at once for an endpoint with a handler), through the
///   same decoding and bookkeeping as the SocketCAN backend;
/// - during bus-off the kernel still accepts frames: `send` returns kSent. The first
///   `kTxQueueLength` of them (Linux's default txqueuelen of a CAN interface) are held in the
///   interface's queue, the rest are accepted and dropped, as by the queueing discipline Linux
///   puts in place while the carrier is down. Nothing is delivered and nothing is received;
/// - the restart (what the interface's `restart-ms` or `ip link set … type can restart` does)
///   discards the held frames and reports "restarted". Linux resets the queue when its link
///   watcher takes the carrier down, at once or within a second of an earlier link event; only
///   a restart before that (bus-offs within a second of each other) would let held frames out,
///   which the model leaves out.

#include <array>
#include <cstddef>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "cablecue/drivers/can_bus.hpp"

namespace cablecue::emulation {

class FakeCanNetwork;

/// One endpoint of a FakeCanNetwork. Frames it sends reach every other endpoint.
class FakeCanBus final : public drivers::CanBus {
 public:
  /// Called for every frame delivered to this endpoint instead of queueing it (for emulated
  /// nodes answering in the same thread).
  using Handler = std::function<void(const drivers::CanFrame&)>;

  FakeCanBus(FakeCanNetwork& network, int index, std::size_t queue_capacity);

  drivers::SendResult send(const drivers::CanFrame& frame) override;
  /// Advances the simulated clock (up to the deadline) until a frame arrives.
  std::size_t receive(std::int64_t deadline_ns, std::span<drivers::CanFrame> out) override;
  /// Removes this endpoint's frames still in flight (delayed) from the network.
  void flush_pending() override;
  drivers::BusState state() const override { return state_; }
  const drivers::BusStatistics& statistics() const override { return stats_; }
  std::int64_t now_ns() const override;

  /// Frames the interface's transmit queue holds during bus-off (Linux's default txqueuelen).
  static constexpr std::size_t kTxQueueLength = 10;

  void set_handler(Handler handler) { handler_ = std::move(handler); }
  /// The controller reports an error: `error_class` is the error frame's can_id without
  /// CAN_ERR_FLAG (linux/can/error.h), `data` its payload. Delivered like a received frame.
  void report_error(std::uint32_t error_class, const std::array<std::uint8_t, 8>& data = {});
  /// The controller goes bus-off and reports it (CAN_ERR_BUSOFF); see the file comment.
  void go_bus_off();
  /// The controller restarts: held frames are discarded and "restarted" is reported
  /// (CAN_ERR_RESTARTED). Nothing happens unless the controller is bus-off.
  void restart();
  /// Whether the controller is bus-off (the truth, which `state()` learns from the reports).
  bool controller_bus_off() const { return controller_bus_off_; }
  /// Frames accepted during the current bus-off and held in the transmit queue, oldest first.
  std::span<const drivers::CanFrame> held_frames() const {
    return std::span<const drivers::CanFrame>(held_.data(), held_count_);
  }
  /// Frames accepted during bus-off that never went out (held and discarded, or dropped).
  std::uint64_t discarded_frames() const { return discarded_; }
  /// The next `count` sends fail with kQueueFull.
  void fail_next_sends(std::uint32_t count) { fail_sends_ = count; }
  /// Frames dropped because this endpoint's receive queue was full.
  std::uint64_t queue_overflows() const { return overflows_; }

 private:
  friend class FakeCanNetwork;
  /// A received frame, or an error report (then `frame.id` is the error class).
  struct Received {
    drivers::CanFrame frame;
    bool error = false;
  };
  void deliver(const drivers::CanFrame& frame);
  void enqueue(const Received& item);
  void apply_error(const drivers::CanFrame& report);

  FakeCanNetwork& network_;
  int index_;
  Handler handler_;
  std::vector<Received> ring_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::uint32_t fail_sends_ = 0;
  std::uint64_t overflows_ = 0;
  bool controller_bus_off_ = false;
  std::array<drivers::CanFrame, kTxQueueLength> held_{};
  std::size_t held_count_ = 0;
  std::uint64_t discarded_ = 0;
  drivers::BusState state_ = drivers::BusState::kActive;
  drivers::BusStatistics stats_;
};

/// The shared medium and clock of fake endpoints.
class FakeCanNetwork {
 public:
  /// `capacity`: frames in flight and per-endpoint receive queue length.
  explicit FakeCanNetwork(std::size_t capacity = 1024);

  /// Adds an endpoint (set-up only; the reference stays valid for the network's life).
  FakeCanBus& add_endpoint();
  /// Called at every tick of the clock (timers of emulated nodes).
  void add_ticker(std::function<void(std::int64_t)> ticker);
  /// Tick period of the tickers (default 1 ms).
  void set_tick_ns(std::int64_t tick_ns) { tick_ns_ = tick_ns > 0 ? tick_ns : 1; }

  /// Every frame is lost (for all receivers) with probability `p`.
  void set_loss_probability(double p, std::uint64_t seed = 1);
  /// Frames arrive `delay_ns` after being sent.
  void set_delay_ns(std::int64_t delay_ns) { delay_ns_ = delay_ns; }

  std::int64_t now_ns() const { return now_ns_; }
  /// Moves the clock to `t`: delivers frames when due and runs the tickers at every tick and at
  /// `t`.
  void advance_to(std::int64_t t);
  /// The earliest of `limit`, the next delivery and the next tick.
  std::int64_t next_event(std::int64_t limit) const;

  std::uint64_t lost_frames() const { return lost_; }
  /// Frames with 11-bit `id` lost by injection since the last `reset_loss_counts`.
  std::uint32_t lost_frames_with_id(std::uint32_t id) const {
    return id < 2048 ? lost_by_id_[id] : 0;
  }
  void reset_loss_counts() { lost_by_id_.fill(0); }
  std::uint64_t sent_frames() const { return sent_; }

 private:
  friend class FakeCanBus;
  struct InFlight {
    std::int64_t due_ns;
    int source;
    drivers::CanFrame frame;
  };
  void submit(int source, const drivers::CanFrame& frame);
  void flush_from(int source, drivers::BusStatistics& stats);
  bool deliver_due(std::int64_t t);
  double uniform();

  std::size_t capacity_;
  std::vector<std::unique_ptr<FakeCanBus>> endpoints_;
  std::vector<std::function<void(std::int64_t)>> tickers_;
  std::vector<InFlight> in_flight_;  // sorted by due time, capacity reserved
  std::int64_t now_ns_ = 0;
  std::int64_t delay_ns_ = 0;
  std::int64_t tick_ns_ = 1'000'000;
  double loss_ = 0.0;
  std::uint64_t rng_ = 1;
  std::uint64_t lost_ = 0;
  std::array<std::uint32_t, 2048> lost_by_id_{};
  std::uint64_t sent_ = 0;
  bool in_advance_ = false;
};

}  // namespace cablecue::emulation
