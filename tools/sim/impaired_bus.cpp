#include "impaired_bus.hpp"

#include <limits>

namespace cablecue::sim {

drivers::SendResult ImpairedBus::send(const drivers::CanFrame& frame) {
  // 11-bit identifiers: every frame the drives send has one below 2048.
  const bool tracked = frame.id < run_.size();
  std::uint32_t& run = tracked ? run_[frame.id] : untracked_run_;
  if (loss_ > 0.0 && uniform_(rng_) < loss_ && (max_run_ == 0 || run < max_run_)) {
    ++run;
    if (tracked) ++dropped_[frame.id];
    ++dropped_total_;
    return drivers::SendResult::kSent;  // lost on the wire, not at the sender
  }
  run = 0;
  if (delay_ns_ == 0) return inner_.send(frame);
  if (count_ == queue_.size()) return drivers::SendResult::kQueueFull;
  queue_[(head_ + count_) % queue_.size()] = Delayed{inner_.now_ns() + delay_ns_, frame};
  ++count_;
  return drivers::SendResult::kSent;
}

std::int64_t ImpairedBus::release(std::int64_t now_ns) {
  while (count_ > 0 && queue_[head_].due_ns <= now_ns) {
    (void)inner_.send(queue_[head_].frame);
    head_ = (head_ + 1) % queue_.size();
    --count_;
  }
  return count_ > 0 ? queue_[head_].due_ns : std::numeric_limits<std::int64_t>::max();
}

}  // namespace cablecue::sim
