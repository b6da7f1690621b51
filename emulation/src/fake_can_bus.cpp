#include "cablecue/emulation/fake_can_bus.hpp"

#include <linux/can/error.h>

#include <algorithm>

namespace cablecue::emulation {

using drivers::account_send;
using drivers::BusState;
using drivers::BusStatistics;
using drivers::CanFrame;
using drivers::SendResult;

FakeCanBus::FakeCanBus(FakeCanNetwork& network, int index, std::size_t queue_capacity)
    : network_(network), index_(index), ring_(queue_capacity) {}

std::int64_t FakeCanBus::now_ns() const {
  return network_.now_ns();
}

SendResult FakeCanBus::send(const CanFrame& frame) {
  SendResult result = SendResult::kSent;
  if (frame.len > 8 || frame.id > ((frame.flags & CanFrame::kExtended) ? 0x1FFFFFFFu : 0x7FFu)) {
    result = SendResult::kInvalidFrame;
  } else if (fail_sends_ > 0) {
    --fail_sends_;
    result = SendResult::kQueueFull;
  }
  account_send(stats_, state_, result, 20);
  if (result != SendResult::kSent) return result;
  if (!controller_bus_off_) {
    network_.submit(index_, frame);
  } else if (held_count_ < held_.size()) {
    held_[held_count_++] = frame;  // accepted by the kernel, waiting for a carrier
  } else {
    ++discarded_;  // accepted and dropped while the carrier is down
  }
  return result;
}

void FakeCanBus::deliver(const CanFrame& frame) {
  if (controller_bus_off_) return;
  if (handler_) {
    ++stats_.rx_frames;
    handler_(frame);
    return;
  }
  enqueue(Received{frame, false});
}

void FakeCanBus::enqueue(const Received& item) {
  if (count_ == ring_.size()) {
    ++overflows_;
    ++stats_.rx_dropped;
    return;
  }
  ring_[(head_ + count_) % ring_.size()] = item;
  ++count_;
}

void FakeCanBus::apply_error(const CanFrame& report) {
  drivers::account_error(stats_, state_, drivers::decode_error_frame(report.id, report.data));
}

std::size_t FakeCanBus::receive(std::int64_t deadline_ns, std::span<CanFrame> out) {
  for (;;) {
    if (count_ > 0 || network_.now_ns() >= deadline_ns) break;
    // Step to the next event (delivery, tick or the deadline) on the simulated clock.
    network_.advance_to(network_.next_event(deadline_ns));
  }
  std::size_t n = 0;
  while (count_ > 0 && n < out.size()) {
    const Received& item = ring_[head_];
    if (item.error) {
      apply_error(item.frame);  // like the kernel's error frames: state, not data
    } else {
      out[n++] = item.frame;
      ++stats_.rx_frames;
    }
    head_ = (head_ + 1) % ring_.size();
    --count_;
  }
  return n;
}

void FakeCanBus::flush_pending() {
  network_.flush_from(index_, stats_);
}

void FakeCanBus::report_error(std::uint32_t error_class, const std::array<std::uint8_t, 8>& data) {
  Received item;
  item.error = true;
  item.frame.id = error_class;
  item.frame.len = 8;
  item.frame.data = data;
  item.frame.timestamp_ns = network_.now_ns();
  if (handler_) {
    apply_error(item.frame);
    return;
  }
  enqueue(item);
}

void FakeCanBus::go_bus_off() {
  if (controller_bus_off_) return;
  controller_bus_off_ = true;
  report_error(CAN_ERR_BUSOFF);
}

void FakeCanBus::restart() {
  if (!controller_bus_off_) return;
  controller_bus_off_ = false;
  discarded_ += held_count_;
  held_count_ = 0;
  report_error(CAN_ERR_RESTARTED);
}

FakeCanNetwork::FakeCanNetwork(std::size_t capacity) : capacity_(capacity) {
  in_flight_.reserve(capacity);
}

FakeCanBus& FakeCanNetwork::add_endpoint() {
  endpoints_.push_back(
      std::make_unique<FakeCanBus>(*this, static_cast<int>(endpoints_.size()), capacity_));
  return *endpoints_.back();
}

void FakeCanNetwork::add_ticker(std::function<void(std::int64_t)> ticker) {
  tickers_.push_back(std::move(ticker));
}

void FakeCanNetwork::set_loss_probability(double p, std::uint64_t seed) {
  loss_ = p;
  rng_ = seed == 0 ? 1 : seed;
}

double FakeCanNetwork::uniform() {
  // xorshift64*
  rng_ ^= rng_ >> 12;
  rng_ ^= rng_ << 25;
  rng_ ^= rng_ >> 27;
  return static_cast<double>((rng_ * 2685821657736338717ull) >> 11) * 0x1.0p-53;
}

void FakeCanNetwork::submit(int source, const CanFrame& frame) {
  ++sent_;
  if (loss_ > 0.0 && uniform() < loss_) {
    ++lost_;
    if (frame.id < lost_by_id_.size()) ++lost_by_id_[frame.id];
    return;
  }
  if (in_flight_.size() == in_flight_.capacity()) {
    ++lost_;
    return;
  }
  InFlight item{now_ns_ + delay_ns_, source, frame};
  item.frame.timestamp_ns = item.due_ns;
  auto pos = std::upper_bound(in_flight_.begin(), in_flight_.end(), item.due_ns,
                              [](std::int64_t t, const InFlight& f) { return t < f.due_ns; });
  in_flight_.insert(pos, item);
  // With no delay and nobody advancing the clock, deliver right away.
  if (delay_ns_ == 0 && !in_advance_) deliver_due(now_ns_);
}

void FakeCanNetwork::flush_from(int source, BusStatistics& stats) {
  const auto before = in_flight_.size();
  std::erase_if(in_flight_, [source](const InFlight& f) { return f.source == source; });
  stats.flushed += before - in_flight_.size();
}

bool FakeCanNetwork::deliver_due(std::int64_t t) {
  bool any = false;
  const bool was = in_advance_;
  in_advance_ = true;
  while (!in_flight_.empty() && in_flight_.front().due_ns <= t) {
    const InFlight item = in_flight_.front();
    in_flight_.erase(in_flight_.begin());
    now_ns_ = std::max(now_ns_, item.due_ns);
    for (auto& e : endpoints_)
      if (e->index_ != item.source) e->deliver(item.frame);
    any = true;
  }
  in_advance_ = was;
  return any;
}

std::int64_t FakeCanNetwork::next_event(std::int64_t limit) const {
  std::int64_t next = std::min(limit, (now_ns_ / tick_ns_ + 1) * tick_ns_);
  if (!in_flight_.empty()) next = std::min(next, std::max(in_flight_.front().due_ns, now_ns_));
  return std::max(next, now_ns_);
}

void FakeCanNetwork::advance_to(std::int64_t t) {
  do {
    const std::int64_t step = next_event(t);
    deliver_due(step);
    now_ns_ = std::max(now_ns_, step);
    const bool was = in_advance_;
    in_advance_ = true;
    for (auto& tick : tickers_) tick(now_ns_);
    in_advance_ = was;
    deliver_due(now_ns_);
  } while (now_ns_ < t);
}

}  // namespace cablecue::emulation
