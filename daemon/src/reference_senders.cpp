#include "cablecue/daemon/reference_senders.hpp"

#include <algorithm>

namespace cablecue::daemon {

std::string format_sender(SenderKey key) {
  const std::uint32_t a = sender_address(key);
  return std::to_string(a >> 24) + "." + std::to_string((a >> 16) & 0xff) + "." +
         std::to_string((a >> 8) & 0xff) + "." + std::to_string(a & 0xff) + ":" +
         std::to_string(sender_port(key));
}

int ReferenceSenders::find(SenderKey sender, std::int64_t now_ns, int keep) noexcept {
  constexpr auto r = std::memory_order_relaxed;
  int chosen = -1;
  for (int i = 0; i < kMaxSenders; ++i) {
    if (entries_[i].sender.load(r) == sender) {
      chosen = i;
      break;
    }
  }
  if (chosen < 0) {
    for (int i = 0; i < kMaxSenders; ++i) {
      if (i == keep) continue;
      const Entry& e = entries_[i];
      if (e.sender.load(r) == 0) {
        chosen = i;
        break;
      }
      if (chosen < 0 || e.last_heard_ns < entries_[chosen].last_heard_ns) chosen = i;
    }
    Entry& e = entries_[chosen];
    e.sender.store(sender, r);
    e.received.store(0, r);
    e.accepted.store(0, r);
    e.rate_limited.store(0, r);
    e.rejected.store(0, r);
    e.tokens = burst_;
    e.last_heard_ns = now_ns;
  }
  Entry& e = entries_[chosen];
  e.tokens =
      std::min(burst_, e.tokens + 1e-9 * static_cast<double>(now_ns - e.last_heard_ns) * rate_hz_);
  e.last_heard_ns = now_ns;
  bump(e.received);
  return chosen;
}

bool ReferenceSenders::take_token(int entry) noexcept {
  Entry& e = entries_[entry];
  if (e.tokens < 1.0) {
    bump(e.rate_limited);
    return false;
  }
  e.tokens -= 1.0;
  return true;
}

int ReferenceSenders::snapshot(std::array<SenderCounts, kMaxSenders>& out) const noexcept {
  constexpr auto r = std::memory_order_relaxed;
  int n = 0;
  for (const Entry& e : entries_) {
    const SenderKey sender = e.sender.load(r);
    if (sender == 0) continue;
    out[n++] = {sender, e.received.load(r), e.accepted.load(r), e.rate_limited.load(r),
                e.rejected.load(r)};
  }
  return n;
}

}  // namespace cablecue::daemon
