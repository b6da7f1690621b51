#include "cablecue/daemon/reference_datagram.hpp"

#include <sodium.h>

#include <bit>
#include <cmath>

namespace cablecue::daemon {

namespace {

// Byte-order independent little-endian access.
template <class T>
T load_le(const std::byte* p) {
  static_assert(std::is_unsigned_v<T>);
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i)
    v = static_cast<T>(v | (static_cast<T>(std::to_integer<unsigned>(p[i])) << (8 * i)));
  return v;
}

double load_f64(const std::byte* p) {
  return std::bit_cast<double>(load_le<std::uint64_t>(p));
}

template <class T>
void store_le(std::byte* p, T v) {
  static_assert(std::is_unsigned_v<T>);
  for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<std::byte>((v >> (8 * i)) & 0xFF);
}

void store_f64(std::byte* p, double v) {
  store_le(p, std::bit_cast<std::uint64_t>(v));
}

static_assert(crypto_auth_hmacsha256_BYTES == kDatagramMacBytes);
static_assert(crypto_auth_hmacsha256_KEYBYTES == config::kReferenceKeyBytes);

// libsodium wants sodium_init() before use; once per process (thread-safe static, no allocation).
bool sodium_ready() noexcept {
  static const bool ready = sodium_init() >= 0;
  return ready;
}

const unsigned char* as_uchar(const std::byte* p) {
  return reinterpret_cast<const unsigned char*>(p);
}

// |a − b| without overflow for any two int64 values.
std::uint64_t distance(std::int64_t a, std::int64_t b) {
  const auto ua = static_cast<std::uint64_t>(a);
  const auto ub = static_cast<std::uint64_t>(b);
  return a >= b ? ua - ub : ub - ua;
}

// The trailer's checks with authentication on (the form is checked): key id, then the MAC over
// every byte before it, then — now that sent_unix_ns is the sender's — the time window.
DatagramStatus check_authentication(std::span<const std::byte> bytes,
                                    const ReferenceAuthentication& auth, std::int64_t realtime_ns,
                                    std::uint32_t key_id, std::int64_t sent_unix_ns) noexcept {
  if (key_id != auth.key_id) return DatagramStatus::kUnknownKey;
  const std::size_t signed_bytes = bytes.size() - kDatagramMacBytes;
  // crypto_auth_hmacsha256_verify compares in constant time (crypto_verify_32).
  if (!sodium_ready() ||
      crypto_auth_hmacsha256_verify(as_uchar(bytes.data() + signed_bytes), as_uchar(bytes.data()),
                                    signed_bytes, auth.key.data()) != 0)
    return DatagramStatus::kBadMac;
  // NaN or a negative window accepts nothing.
  const double window_ns = auth.time_window_s * 1e9;
  if (!(static_cast<double>(distance(realtime_ns, sent_unix_ns)) <= window_ns))
    return DatagramStatus::kOutsideTimeWindow;
  return DatagramStatus::kAccepted;
}

}  // namespace

const char* to_string(DatagramStatus status) {
  switch (status) {
    case DatagramStatus::kAccepted:
      return "accepted";
    case DatagramStatus::kTooShort:
      return "too_short";
    case DatagramStatus::kBadMagic:
      return "bad_magic";
    case DatagramStatus::kBadVersion:
      return "bad_version";
    case DatagramStatus::kCountOutOfRange:
      return "count_out_of_range";
    case DatagramStatus::kSizeMismatch:
      return "size_mismatch";
    case DatagramStatus::kBadReserved:
      return "bad_reserved";
    case DatagramStatus::kUnauthenticated:
      return "unauthenticated";
    case DatagramStatus::kUnknownKey:
      return "unknown_key";
    case DatagramStatus::kBadMac:
      return "bad_mac";
    case DatagramStatus::kOutsideTimeWindow:
      return "outside_time_window";
    case DatagramStatus::kNonFinite:
      return "non_finite";
    case DatagramStatus::kOutOfRange:
      return "out_of_range";
    case DatagramStatus::kBadSpacing:
      return "bad_spacing";
    case DatagramStatus::kOldSequence:
      return "old_sequence";
    case DatagramStatus::kForeignSender:
      return "foreign_sender";
  }
  return "unknown";
}

DatagramStatus parse_reference_datagram(std::span<const std::byte> bytes,
                                        const ReferenceBounds& bounds, ReferenceDatagram& out,
                                        const ReferenceAuthentication* auth,
                                        std::int64_t realtime_ns) noexcept {
  // Form.
  if (bytes.size() < kDatagramHeaderBytes) return DatagramStatus::kTooShort;
  const std::byte* p = bytes.data();
  if (load_le<std::uint32_t>(p) != kDatagramMagic) return DatagramStatus::kBadMagic;
  const std::uint16_t version = load_le<std::uint16_t>(p + 4);
  if (version != kDatagramVersion && version != kDatagramVersionAuthenticated)
    return DatagramStatus::kBadVersion;
  const bool has_trailer = version == kDatagramVersionAuthenticated;
  const int count = load_le<std::uint16_t>(p + 6);
  if (count < 1 || count > kDatagramMaxSamples) return DatagramStatus::kCountOutOfRange;
  if (bytes.size() != (has_trailer ? authenticated_datagram_size(count) : datagram_size(count)))
    return DatagramStatus::kSizeMismatch;
  out.version = version;
  out.key_id = 0;
  out.sent_unix_ns = 0;
  out.authenticated = false;
  if (has_trailer) {
    const std::byte* trailer = p + datagram_size(count);
    if (load_le<std::uint32_t>(trailer + 4) != 0) return DatagramStatus::kBadReserved;
    out.key_id = load_le<std::uint32_t>(trailer);
    out.sent_unix_ns = static_cast<std::int64_t>(load_le<std::uint64_t>(trailer + 8));
  }

  // Authentication, before anything of the content is trusted.
  if (auth != nullptr && auth->enabled) {
    if (!has_trailer) return DatagramStatus::kUnauthenticated;
    const DatagramStatus status =
        check_authentication(bytes, *auth, realtime_ns, out.key_id, out.sent_unix_ns);
    if (status != DatagramStatus::kAccepted) return status;
    out.authenticated = true;
  }

  // Values.
  out.sequence = load_le<std::uint64_t>(p + 8);
  out.t0 = load_f64(p + 16);
  out.dt = count > 1 ? load_f64(p + 24) : 0.0;
  out.count = count;
  if (!std::isfinite(out.t0) || !std::isfinite(out.dt)) return DatagramStatus::kNonFinite;

  const std::byte* s = p + kDatagramHeaderBytes;
  const std::size_t n_values = static_cast<std::size_t>(kSampleValues * count);
  bool finite = true;
  bool in_range = true;
  for (std::size_t i = 0; i < n_values; ++i) {
    const double v = load_f64(s + 8 * i);
    out.values[i] = v;
    finite = finite && std::isfinite(v);
    const double bound =
        (i % kSampleValues) < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
    in_range = in_range && std::abs(v) <= bound;
  }
  if (!finite) return DatagramStatus::kNonFinite;
  if (!in_range) return DatagramStatus::kOutOfRange;
  if (count > 1 && !(out.dt >= bounds.sample_spacing_min && out.dt <= bounds.sample_spacing_max))
    return DatagramStatus::kBadSpacing;
  return DatagramStatus::kAccepted;
}

std::size_t encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                      std::span<const double> samples, int count,
                                      std::span<std::byte> out) {
  if (count < 1 || count > kDatagramMaxSamples) return 0;
  const std::size_t n_values = static_cast<std::size_t>(kSampleValues * count);
  const std::size_t size = datagram_size(count);
  if (samples.size() < n_values || out.size() < size) return 0;
  std::byte* p = out.data();
  store_le<std::uint32_t>(p, kDatagramMagic);
  store_le<std::uint16_t>(p + 4, kDatagramVersion);
  store_le<std::uint16_t>(p + 6, static_cast<std::uint16_t>(count));
  store_le<std::uint64_t>(p + 8, sequence);
  store_f64(p + 16, t0);
  store_f64(p + 24, dt);
  for (std::size_t i = 0; i < n_values; ++i)
    store_f64(p + kDatagramHeaderBytes + 8 * i, samples[i]);
  return size;
}

std::vector<std::byte> encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                                 std::span<const double> samples, int count) {
  if (count < 1 || count > kDatagramMaxSamples) return {};
  std::vector<std::byte> out(datagram_size(count));
  if (encode_reference_datagram(sequence, t0, dt, samples, count, out) == 0) return {};
  return out;
}

std::size_t encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                      std::span<const double> samples, int count,
                                      const ReferenceKey& key, std::uint32_t key_id,
                                      std::int64_t sent_unix_ns, std::span<std::byte> out) {
  if (count < 1 || count > kDatagramMaxSamples) return 0;
  const std::size_t size = authenticated_datagram_size(count);
  if (out.size() < size || !sodium_ready()) return 0;
  if (encode_reference_datagram(sequence, t0, dt, samples, count, out) == 0) return 0;
  std::byte* p = out.data();
  store_le<std::uint16_t>(p + 4, kDatagramVersionAuthenticated);
  std::byte* trailer = p + datagram_size(count);
  store_le<std::uint32_t>(trailer, key_id);
  store_le<std::uint32_t>(trailer + 4, 0);
  store_le<std::uint64_t>(trailer + 8, static_cast<std::uint64_t>(sent_unix_ns));
  const std::size_t signed_bytes = size - kDatagramMacBytes;
  crypto_auth_hmacsha256(reinterpret_cast<unsigned char*>(p + signed_bytes), as_uchar(p),
                         signed_bytes, key.data());
  return size;
}

std::vector<std::byte> encode_reference_datagram(std::uint64_t sequence, double t0, double dt,
                                                 std::span<const double> samples, int count,
                                                 const ReferenceKey& key, std::uint32_t key_id,
                                                 std::int64_t sent_unix_ns) {
  if (count < 1 || count > kDatagramMaxSamples) return {};
  std::vector<std::byte> out(authenticated_datagram_size(count));
  if (encode_reference_datagram(sequence, t0, dt, samples, count, key, key_id, sent_unix_ns, out) ==
      0)
    return {};
  return out;
}

const SequenceTracker::Sender* SequenceTracker::find(std::uint32_t address,
                                                     std::uint16_t port) const noexcept {
  for (const auto& s : senders_)
    if (s.used && s.address == address && s.port == port) return &s;
  return nullptr;
}

SequenceTracker::Sender* SequenceTracker::find(std::uint32_t address, std::uint16_t port) noexcept {
  for (auto& s : senders_)
    if (s.used && s.address == address && s.port == port) return &s;
  return nullptr;
}

bool SequenceTracker::would_accept(std::uint32_t address, std::uint16_t port,
                                   std::uint64_t sequence, std::int64_t now_ns) const noexcept {
  const Sender* s = find(address, port);
  if (s == nullptr || now_ns - s->last_heard_ns > forget_after_ns_) return true;
  return sequence > s->last_sequence;
}

bool SequenceTracker::accept(std::uint32_t address, std::uint16_t port, std::uint64_t sequence,
                             std::int64_t now_ns) noexcept {
  if (!would_accept(address, port, sequence, now_ns)) return false;
  Sender* slot = find(address, port);
  if (slot == nullptr) {
    // A free slot, else the one heard least recently.
    slot = &senders_[0];
    for (auto& s : senders_) {
      if (!s.used) {
        slot = &s;
        break;
      }
      if (s.last_heard_ns < slot->last_heard_ns) slot = &s;
    }
  }
  *slot = Sender{true, address, port, sequence, now_ns};
  return true;
}

}  // namespace cablecue::daemon
