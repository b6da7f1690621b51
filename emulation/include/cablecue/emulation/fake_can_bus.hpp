#pragma once
/// @file
/// In-process fake CAN network for unit tests: any number of endpoints, a simulated clock
/// (discrete events, so tests are deterministic and take no wall time), and injectable frame
/// loss, delay, full transmit queues and bus-off.

#include <array>
#include <cstddef>
#include <functional>
#include <memory>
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

  void set_handler(Handler handler) { handler_ = std::move(handler); }
  /// Bus-off on (sends fail with kBusDown, nothing is received) or off again (restart).
  void set_bus_off(bool bus_off);
  /// The next `count` sends fail with kQueueFull.
  void fail_next_sends(std::uint32_t count) { fail_sends_ = count; }
  /// Frames dropped because this endpoint's receive queue was full.
  std::uint64_t queue_overflows() const { return overflows_; }

 private:
  friend class FakeCanNetwork;
  void deliver(const drivers::CanFrame& frame);

  FakeCanNetwork& network_;
  int index_;
  Handler handler_;
  std::vector<drivers::CanFrame> ring_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::uint32_t fail_sends_ = 0;
  std::uint64_t overflows_ = 0;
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
