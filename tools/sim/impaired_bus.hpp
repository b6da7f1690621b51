#pragma once
/// @file
/// A CanBus decorator for the drive emulator's transmissions: injected frame loss (counted per
/// COB-ID) and added delay (a fixed-capacity queue released by `release`).
///
/// Loss is random with probability p per frame. Optionally the runs are bounded: at most
/// `max_run` frames of one COB-ID lost in a row. Bounded loss is how a test shows that losses
/// *below* the master's thresholds (missing_pdo_fault_count − 1 TPDOs in a row, as many
/// heartbeats) are ridden through with certainty; unbounded random loss trips them with a
/// probability that grows with p³ and the ride's length.

#include <array>
#include <cstdint>
#include <random>

#include "cablecue/drivers/can_bus.hpp"

namespace cablecue::sim {

class ImpairedBus final : public drivers::CanBus {
 public:
  static constexpr std::size_t kQueueCapacity = 1024;

  explicit ImpairedBus(drivers::CanBus& inner, std::uint64_t seed = 1)
      : inner_(inner), rng_(seed) {}

  /// Loss probability p ∈ [0, 1] per frame; `max_run` > 0 bounds the frames of one COB-ID lost
  /// in a row (0: unbounded).
  void set_loss_probability(double p, std::uint32_t max_run = 0) {
    loss_ = p < 0.0 ? 0.0 : (p > 1.0 ? 1.0 : p);
    max_run_ = max_run;
    run_.fill(0);
    untracked_run_ = 0;
  }
  void set_delay_ns(std::int64_t d) { delay_ns_ = d < 0 ? 0 : d; }
  double loss_probability() const { return loss_; }
  std::uint32_t loss_max_run() const { return max_run_; }
  std::int64_t delay_ns() const { return delay_ns_; }

  /// Dropped (lost) frames with COB-ID `id`.
  std::uint64_t dropped(std::uint32_t id) const { return id < 2048 ? dropped_[id] : 0; }
  std::uint64_t dropped_total() const { return dropped_total_; }

  /// Sends the delayed frames that are due; returns the next due time (or INT64_MAX).
  std::int64_t release(std::int64_t now_ns);

  drivers::SendResult send(const drivers::CanFrame& frame) override;
  std::size_t receive(std::int64_t deadline_ns, std::span<drivers::CanFrame> out) override {
    return inner_.receive(deadline_ns, out);
  }
  void flush_pending() override { count_ = 0; }
  drivers::BusState state() const override { return inner_.state(); }
  const drivers::BusStatistics& statistics() const override { return inner_.statistics(); }
  std::int64_t now_ns() const override { return inner_.now_ns(); }

 private:
  struct Delayed {
    std::int64_t due_ns;
    drivers::CanFrame frame;
  };
  drivers::CanBus& inner_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  double loss_ = 0.0;
  std::uint32_t max_run_ = 0;
  std::array<std::uint32_t, 2048> run_{};  ///< frames of each COB-ID lost in a row
  std::uint32_t untracked_run_ = 0;
  std::int64_t delay_ns_ = 0;
  std::array<Delayed, kQueueCapacity> queue_{};
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::array<std::uint64_t, 2048> dropped_{};
  std::uint64_t dropped_total_ = 0;
};

}  // namespace cablecue::sim
