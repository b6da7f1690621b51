#pragma once
/// @file
/// The senders the UDP reference input has heard (docs/interfaces.md, "Senders and the run's
/// session"): a fixed table of `kMaxSenders` (IPv4 address, port) entries, each with its own
/// token bucket, so a flood from one sender spends only its own budget, and its own counts for
/// the daemon's status. A sender not in the table takes a free entry or the least recently heard
/// one; the entry of the run's session sender is never taken.
///
/// Threads: `find`, `take_token`, `count_*` on the receiver thread only (allocation-free,
/// noexcept); `snapshot` from any thread (relaxed atomics: each figure is exact, an entry being
/// replaced at that moment may show a mix of its old and new sender).

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

namespace cablecue::daemon {

/// Address and port of a sender as one value: address << 16 | port (host byte order). 0 is no
/// sender (port 0 never sends).
using SenderKey = std::uint64_t;
constexpr SenderKey sender_key(std::uint32_t address, std::uint16_t port) noexcept {
  return static_cast<SenderKey>(address) << 16 | port;
}
constexpr std::uint32_t sender_address(SenderKey key) noexcept {
  return static_cast<std::uint32_t>(key >> 16);
}
constexpr std::uint16_t sender_port(SenderKey key) noexcept {
  return static_cast<std::uint16_t>(key & 0xffff);
}

/// "a.b.c.d:port" (allocates: for status and logs).
std::string format_sender(SenderKey key);

/// What one sender did while it had its entry.
struct SenderCounts {
  SenderKey sender = 0;
  std::uint64_t received = 0;      ///< datagrams from it (past the allow-list)
  std::uint64_t accepted = 0;      ///< published
  std::uint64_t rate_limited = 0;  ///< dropped above its own rate limit
  std::uint64_t rejected = 0;      ///< rejected by a check (foreign_sender included)
};

class ReferenceSenders {
 public:
  static constexpr int kMaxSenders = 16;

  /// `rate_hz` and `burst` of each sender's token bucket.
  ReferenceSenders(double rate_hz, double burst) noexcept : rate_hz_(rate_hz), burst_(burst) {}

  /// The entry of `sender`, taking a free one or the least recently heard other than `keep`
  /// (a fresh entry starts with a full bucket and zero counts); its `received` counted.
  int find(SenderKey sender, std::int64_t now_ns, int keep) noexcept;
  /// Spends one token of entry `entry`'s bucket (refilled by find()); false (counted) when it
  /// has none.
  bool take_token(int entry) noexcept;
  void count_accepted(int entry) noexcept { bump(entries_[entry].accepted); }
  void count_rejected(int entry) noexcept { bump(entries_[entry].rejected); }
  SenderKey sender(int entry) const noexcept {
    return entries_[entry].sender.load(std::memory_order_relaxed);
  }

  /// The entries in use (any thread); returns how many were written into `out`.
  int snapshot(std::array<SenderCounts, kMaxSenders>& out) const noexcept;

 private:
  struct Entry {
    std::atomic<SenderKey> sender{0};
    std::atomic<std::uint64_t> received{0}, accepted{0}, rate_limited{0}, rejected{0};
    // Receiver thread only.
    std::int64_t last_heard_ns = 0;
    double tokens = 0.0;
  };
  static void bump(std::atomic<std::uint64_t>& c) noexcept {
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

  double rate_hz_;
  double burst_;
  std::array<Entry, kMaxSenders> entries_{};
};

}  // namespace cablecue::daemon
