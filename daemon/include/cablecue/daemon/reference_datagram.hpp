#pragma once
/// @file
/// The reference datagram of docs/interfaces.md (UDP, little-endian): a 32-byte header followed by
/// n samples of (f_x, f_y, f_z, ω_x, ω_y, ω_z) as f64.
///
/// | offset | type | field                                          |
/// |--------|------|------------------------------------------------|
/// | 0      | u32  | magic 0x43434652                               |
/// | 4      | u16  | version = 1                                    |
/// | 6      | u16  | n, 1 … 1000                                    |
/// | 8      | u64  | sequence number, strictly increasing per sender |
/// | 16     | f64  | t0, sender's clock, s                          |
/// | 24     | f64  | dt, s (ignored when n = 1)                     |
/// | 32     | 48·n | samples                                        |
///
/// `parse_reference_datagram` validates form and values into a preallocated
/// `ReferenceDatagram` (no allocation, no exceptions); the sequence check is stateful and lives
/// in `SequenceTracker`. Every rejection has its own `DatagramStatus` so it can be counted.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "cablecue/config/reference_settings.hpp"

namespace cablecue::daemon {

inline constexpr std::uint32_t kDatagramMagic = 0x43434652;
inline constexpr std::uint16_t kDatagramVersion = 1;
inline constexpr std::size_t kDatagramHeaderBytes = 32;
inline constexpr std::size_t kDatagramSampleBytes = 48;  ///< 6 × f64
inline constexpr int kDatagramMaxSamples = 1000;
inline constexpr std::size_t kDatagramMaxBytes =
    kDatagramHeaderBytes + kDatagramSampleBytes * kDatagramMaxSamples;
inline constexpr int kSampleValues = 6;  ///< f_x, f_y, f_z, ω_x, ω_y, ω_z

/// Outcome of parsing one datagram. Every value but kAccepted is a rejection class.
enum class DatagramStatus : std::uint8_t {
  kAccepted = 0,
  kTooShort,         ///< fewer than 32 bytes
  kBadMagic,         ///< magic ≠ 0x43434652
  kBadVersion,       ///< version ≠ 1
  kCountOutOfRange,  ///< n ∉ [1, 1000]
  kSizeMismatch,     ///< size ≠ 32 + 48·n
  kNonFinite,        ///< t0, dt (n > 1) or a sample is NaN or infinite
  kOutOfRange,       ///< |f_i| or |ω_i| beyond the configured bounds
  kBadSpacing,       ///< n > 1 and dt outside the configured range
  kOldSequence,      ///< sequence number not greater than the sender's last accepted one
  kForeignSender,    ///< a run's session is open and another sender owns it
};
inline constexpr int kDatagramStatusCount = 11;

/// Short stable name of a status ("accepted", "too_short", ...), used in counters and logs.
const char* to_string(DatagramStatus status);

/// Bounds a datagram's values must respect (config: `daemon.reference`).
using config::ReferenceBounds;

/// A parsed datagram: fixed capacity (1000 samples), so parsing never allocates.
struct ReferenceDatagram {
  std::uint64_t sequence = 0;
  double t0 = 0.0;  ///< s, sender's clock
  double dt = 0.0;  ///< s; 0 when count == 1
  int count = 0;    ///< samples, 1 … 1000
  /// Sample k occupies values[6k … 6k+5] (column-major 6 × count).
  std::array<double, kSampleValues * kDatagramMaxSamples> values{};

  const double* sample(int k) const { return values.data() + kSampleValues * k; }
};

/// Parses and validates `bytes` (form and values; not the sequence). On kAccepted `out` holds
/// the datagram; otherwise `out` is unspecified. Checks run in the order of DatagramStatus.
DatagramStatus parse_reference_datagram(std::span<const std::byte> bytes,
                                        const ReferenceBounds& bounds, ReferenceDatagram& out);

/// Bytes of a datagram with `count` samples.
constexpr std::size_t datagram_size(int count) {
  return kDatagramHeaderBytes + kDatagramSampleBytes * static_cast<std::size_t>(count);
}

/// Writes a datagram into `out` (little-endian). `samples` holds 6·count values (column-major).
/// Returns the bytes written, or 0 when count ∉ [1, 1000] or `out` is too small. Values are not
/// validated: tests use this to build bad datagrams too.
std::size_t encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                      std::span<const double> samples, int count,
                                      std::span<std::byte> out);

/// Convenience for tools and tests (allocates): the encoded datagram, empty on bad arguments.
std::vector<std::byte> encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                                 std::span<const double> samples, int count);

/// Strictly-increasing sequence numbers per sender (IPv4 address and port), for a fixed number of
/// senders (least recently heard replaced first). A sender silent for longer than `forget_after_ns`
/// starts afresh, so a restarted vehicle simulation is accepted again.
class SequenceTracker {
 public:
  static constexpr int kMaxSenders = 16;

  explicit SequenceTracker(std::int64_t forget_after_ns = 1'000'000'000) noexcept
      : forget_after_ns_(forget_after_ns) {}

  /// True (and remembers `sequence`) when `sequence` is newer than the sender's last accepted
  /// one or the sender is new or forgotten; false for an old or replayed sequence.
  bool accept(std::uint32_t address, std::uint16_t port, std::uint64_t sequence,
              std::int64_t now_ns) noexcept;

  /// Whether accept() would succeed, without remembering anything.
  bool would_accept(std::uint32_t address, std::uint16_t port, std::uint64_t sequence,
                    std::int64_t now_ns) const noexcept;

  void clear() noexcept { senders_ = {}; }

 private:
  struct Sender {
    bool used = false;
    std::uint32_t address = 0;
    std::uint16_t port = 0;
    std::uint64_t last_sequence = 0;
    std::int64_t last_heard_ns = 0;
  };
  const Sender* find(std::uint32_t address, std::uint16_t port) const noexcept;
  Sender* find(std::uint32_t address, std::uint16_t port) noexcept;

  std::int64_t forget_after_ns_;
  std::array<Sender, kMaxSenders> senders_{};
};

}  // namespace cablecue::daemon
