#pragma once
/// @file
/// The reference datagram of docs/interfaces.md (UDP, little-endian): a 32-byte header followed by
/// n samples of (f_x, f_y, f_z, ω_x, ω_y, ω_z) as f64; version 2 adds a 48-byte trailer that
/// authenticates it (HMAC-SHA-256 with a shared key).
///
/// | offset     | type | field                                                  |
/// |------------|------|--------------------------------------------------------|
/// | 0          | u32  | magic 0x43434652                                       |
/// | 4          | u16  | version: 1, or 2 (with the trailer)                    |
/// | 6          | u16  | n, 1 … 1000                                            |
/// | 8          | u64  | sequence number, strictly increasing per sender        |
/// | 16         | f64  | t0, sender's clock, s                                  |
/// | 24         | f64  | dt, s (ignored when n = 1)                             |
/// | 32         | 48·n | samples                                                |
/// | 32 + 48·n  | u32  | key_id (version 2 only, as is the rest)                |
/// | 36 + 48·n  | u32  | reserved, 0                                            |
/// | 40 + 48·n  | i64  | sent_unix_ns: the sender's CLOCK_REALTIME when sent, ns |
/// | 48 + 48·n  | 32 B | HMAC-SHA-256(key, every byte before it)                |
///
/// `parse_reference_datagram` validates form, authentication and values into a preallocated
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
inline constexpr std::uint16_t kDatagramVersion = 1;               ///< unauthenticated
inline constexpr std::uint16_t kDatagramVersionAuthenticated = 2;  ///< with the trailer
inline constexpr std::size_t kDatagramHeaderBytes = 32;
inline constexpr std::size_t kDatagramSampleBytes = 48;   ///< 6 × f64
inline constexpr std::size_t kDatagramTrailerBytes = 48;  ///< key_id, reserved, sent, MAC
inline constexpr std::size_t kDatagramMacBytes = 32;      ///< HMAC-SHA-256
inline constexpr int kDatagramMaxSamples = 1000;
/// The longest datagram: version 2 with 1000 samples.
inline constexpr std::size_t kDatagramMaxBytes =
    kDatagramHeaderBytes + kDatagramSampleBytes * kDatagramMaxSamples + kDatagramTrailerBytes;
inline constexpr int kSampleValues = 6;  ///< f_x, f_y, f_z, ω_x, ω_y, ω_z

/// Outcome of parsing one datagram. Every value but kAccepted is a rejection class. The checks
/// run in this order (kOldSequence, SequenceTracker's, last): form, then authentication before
/// any value is trusted, then the values.
enum class DatagramStatus : std::uint8_t {
  kAccepted = 0,
  kTooShort,           ///< fewer than 32 bytes
  kBadMagic,           ///< magic ≠ 0x43434652
  kBadVersion,         ///< version ∉ {1, 2}
  kCountOutOfRange,    ///< n ∉ [1, 1000]
  kSizeMismatch,       ///< size ≠ 32 + 48·n (version 1) or 32 + 48·n + 48 (version 2)
  kBadReserved,        ///< version 2 and the trailer's reserved u32 ≠ 0
  kUnauthenticated,    ///< version 1 while authentication is on
  kUnknownKey,         ///< authentication on and key_id ≠ the configured one
  kBadMac,             ///< authentication on and the MAC does not match
  kOutsideTimeWindow,  ///< authentication on and |realtime − sent_unix_ns| > the time window
  kNonFinite,          ///< t0, dt (n > 1) or a sample is NaN or infinite
  kOutOfRange,         ///< |f_i| or |ω_i| beyond the configured bounds
  kBadSpacing,         ///< n > 1 and dt outside the configured range
  kOldSequence,        ///< sequence number not greater than the sender's last accepted one
  kForeignSender,      ///< a run's session is open and another sender owns it
};
inline constexpr int kDatagramStatusCount = static_cast<int>(DatagramStatus::kForeignSender) + 1;

/// Short stable name of a status ("accepted", "too_short", ...), used in counters and logs.
const char* to_string(DatagramStatus status);

/// Bounds a datagram's values must respect (config: `daemon.reference`).
using config::ReferenceBounds;
/// Authentication of datagrams (config: `daemon.reference.authentication`).
using config::ReferenceAuthentication;
/// The shared key of version-2 datagrams.
using ReferenceKey = std::array<unsigned char, config::kReferenceKeyBytes>;

/// A parsed datagram: fixed capacity (1000 samples), so parsing never allocates.
struct ReferenceDatagram {
  std::uint16_t version = 0;  ///< 1 or 2
  /// Version 2: the trailer's key id and the sender's CLOCK_REALTIME at sending, ns since the
  /// epoch (0 for version 1). Trust them only when `authenticated`.
  std::uint32_t key_id = 0;
  std::int64_t sent_unix_ns = 0;
  bool authenticated = false;  ///< the MAC was verified (authentication on)
  std::uint64_t sequence = 0;
  double t0 = 0.0;  ///< s, sender's clock
  double dt = 0.0;  ///< s; 0 when count == 1
  int count = 0;    ///< samples, 1 … 1000
  /// Sample k occupies values[6k … 6k+5] (column-major 6 × count).
  std::array<double, kSampleValues * kDatagramMaxSamples> values{};

  const double* sample(int k) const { return values.data() + kSampleValues * k; }
};

/// Parses and validates `bytes`: form, authentication and values (not the sequence). On
/// kAccepted `out` holds the datagram; otherwise `out` is unspecified. Checks run in the order of
/// DatagramStatus; the first failing one is returned.
///
/// Authentication is on when `auth` is not null and `auth->enabled`: then only version 2 is
/// accepted (version 1: kUnauthenticated), with `auth->key_id` (else kUnknownKey), a MAC that
/// matches (compared in constant time; else kBadMac) and |`realtime_ns` − sent_unix_ns| ≤
/// `auth->time_window_s` (else kOutsideTimeWindow), `realtime_ns` being the receiver's
/// CLOCK_REALTIME now; `out.authenticated` is then true. Authentication off: version 1 as always,
/// and version 2 is accepted with its trailer read but neither MAC nor time checked
/// (`out.authenticated` false). No allocation, no exceptions.
DatagramStatus parse_reference_datagram(std::span<const std::byte> bytes,
                                        const ReferenceBounds& bounds, ReferenceDatagram& out,
                                        const ReferenceAuthentication* auth = nullptr,
                                        std::int64_t realtime_ns = 0) noexcept;

/// Bytes of a version-1 datagram with `count` samples.
constexpr std::size_t datagram_size(int count) {
  return kDatagramHeaderBytes + kDatagramSampleBytes * static_cast<std::size_t>(count);
}
/// Bytes of a version-2 (authenticated) datagram with `count` samples.
constexpr std::size_t authenticated_datagram_size(int count) {
  return datagram_size(count) + kDatagramTrailerBytes;
}

/// Writes a version-1 datagram into `out` (little-endian). `samples` holds 6·count values
/// (column-major). Returns the bytes written, or 0 when count ∉ [1, 1000] or `out` is too small.
/// Values are not validated: tests use this to build bad datagrams too.
std::size_t encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                      std::span<const double> samples, int count,
                                      std::span<std::byte> out);

/// Convenience for tools and tests (allocates): the encoded datagram, empty on bad arguments.
std::vector<std::byte> encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                                 std::span<const double> samples, int count);

/// Writes a version-2 datagram signed with `key` into `out`: the version-1 form with version 2,
/// then key_id, reserved 0, `sent_unix_ns` (the sender's CLOCK_REALTIME, ns) and the
/// HMAC-SHA-256 of every byte before it. Returns the bytes written
/// (authenticated_datagram_size(count)), or 0 as the version-1 encoder. No allocation.
std::size_t encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                      std::span<const double> samples, int count,
                                      const ReferenceKey& key, std::uint32_t key_id,
                                      std::int64_t sent_unix_ns, std::span<std::byte> out);

/// Convenience for tools and tests (allocates): the signed datagram, empty on bad arguments.
std::vector<std::byte> encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                                 std::span<const double> samples, int count,
                                                 const ReferenceKey& key, std::uint32_t key_id,
                                                 std::int64_t sent_unix_ns);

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
