// Fuzz target: the UDP reference datagram parser (docs/interfaces.md), the per-sender sequence
// check and the resampling of what is accepted. The input is one datagram or several concatenated
// (each as long as its header's n and version say, the last one whatever is left), from senders
// chosen by the top byte of their sequence numbers and arriving 20 ms apart. Every datagram is
// parsed with authentication off and on (the key below, kFuzzKeyId, a 1 s window around a
// CLOCK_REALTIME starting at kFuzzRealtimeNs): each time it is either rejected with a status or
// parsed into finite, bounded samples that encode back to the same bytes, and what
// authentication accepts, the parser without it accepts too (the checks only add).
#include <cmath>
#include <cstring>
#include <memory>
#include <span>
#include <string_view>

#include "cablecue/daemon/reference_datagram.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "fuzz_input.hpp"
#include "fuzz_targets.hpp"

namespace cablecue::fuzz {

namespace {

using namespace cablecue::daemon;

constexpr std::int64_t kArrivalSpacingNs = 20'000'000;
constexpr double kSampleTime = 0.05;  // the controller grid T
// The seed corpus's signed datagrams (make-corpus) use this key (bytes 0x00 … 0x1f), key id and
// sent time.
constexpr std::uint32_t kFuzzKeyId = 7;
constexpr std::int64_t kFuzzRealtimeNs = 1'700'000'000'000'000'000;

ReferenceAuthentication fuzz_authentication() {
  ReferenceAuthentication a;
  a.enabled = true;
  a.key_id = kFuzzKeyId;
  for (std::size_t i = 0; i < a.key.size(); ++i) a.key[i] = static_cast<unsigned char>(i);
  a.time_window_s = 1.0;
  return a;
}

// The bytes the next datagram of `bytes` occupies: its declared size when the header is
// readable and the rest is at least that long, else everything.
std::size_t next_datagram_size(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kDatagramHeaderBytes) return bytes.size();
  const int n = bytes[6] | (bytes[7] << 8);
  if (n < 1 || n > kDatagramMaxSamples) return bytes.size();
  const bool v2 = (bytes[4] | (bytes[5] << 8)) == kDatagramVersionAuthenticated;
  return std::min(bytes.size(), v2 ? authenticated_datagram_size(n) : datagram_size(n));
}

struct Workspace {
  ReferenceDatagram datagram;
  std::array<double, kSampleValues * kMaxReferenceColumns> grid{};
  std::array<std::byte, kDatagramMaxBytes> encoded{};
};

void check_accepted(const ReferenceDatagram& d, std::span<const std::byte> bytes,
                    const ReferenceBounds& bounds, Workspace& w) {
  FUZZ_CHECK(d.count >= 1 && d.count <= kDatagramMaxSamples);
  FUZZ_CHECK(d.version == kDatagramVersion || d.version == kDatagramVersionAuthenticated);
  const bool v2 = d.version == kDatagramVersionAuthenticated;
  FUZZ_CHECK(bytes.size() == (v2 ? authenticated_datagram_size(d.count) : datagram_size(d.count)));
  if (!v2) FUZZ_CHECK(d.key_id == 0 && d.sent_unix_ns == 0 && !d.authenticated);
  FUZZ_CHECK(std::isfinite(d.t0) && std::isfinite(d.dt));
  if (d.count > 1)
    FUZZ_CHECK(d.dt >= bounds.sample_spacing_min && d.dt <= bounds.sample_spacing_max);
  for (int k = 0; k < d.count; ++k)
    for (int i = 0; i < kSampleValues; ++i) {
      const double v = d.sample(k)[i];
      const double bound = i < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
      FUZZ_CHECK(std::isfinite(v) && std::abs(v) <= bound);
    }
  // Encoding what was parsed gives the same bytes (dt is not read when n = 1; the MAC is
  // reproduced only with the key, when authenticated and dt was read).
  const auto values = std::span(d.values.data(), kSampleValues * d.count);
  const ReferenceAuthentication auth = fuzz_authentication();
  const std::size_t n =
      v2 ? encode_reference_datagram(d.sequence, d.t0, d.dt, values, d.count, auth.key, d.key_id,
                                     d.sent_unix_ns, w.encoded)
         : encode_reference_datagram(d.sequence, d.t0, d.dt, values, d.count, w.encoded);
  FUZZ_CHECK(n == bytes.size());
  const std::size_t compared = v2 ? n - kDatagramMacBytes : n;
  FUZZ_CHECK(std::memcmp(w.encoded.data(), bytes.data(), 24) == 0);
  FUZZ_CHECK(std::memcmp(w.encoded.data() + 32, bytes.data() + 32, compared - 32) == 0);
  if (d.count > 1) FUZZ_CHECK(std::memcmp(w.encoded.data() + 24, bytes.data() + 24, 8) == 0);
  if (d.authenticated && d.count > 1)
    FUZZ_CHECK(std::memcmp(w.encoded.data(), bytes.data(), n) == 0);

  // Resampling interpolates: column 0 is the first sample, every value stays within the bounds
  // (up to the rounding of (1 - a)·lo + a·hi).
  const int columns = resample_onto_grid(d, kSampleTime, w.grid.data(), kMaxReferenceColumns);
  FUZZ_CHECK(columns >= 1 && columns <= kMaxReferenceColumns);
  if (d.count == 1) FUZZ_CHECK(columns == 1);
  for (std::size_t i = 0; i < kSampleValues; ++i) FUZZ_CHECK(w.grid[i] == d.values[i]);
  for (int j = 0; j < columns; ++j)
    for (int i = 0; i < kSampleValues; ++i) {
      const double v = w.grid[static_cast<std::size_t>(kSampleValues * j + i)];
      const double bound = i < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
      FUZZ_CHECK(std::isfinite(v) && std::abs(v) <= bound * (1.0 + 1e-12));
    }
}

}  // namespace

int fuzz_reference_datagram(const std::uint8_t* data, std::size_t size) {
  static const auto workspace = std::make_unique<Workspace>();  // 100 kB, made once
  Workspace& w = *workspace;
  const ReferenceBounds bounds;
  const ReferenceAuthentication auth = fuzz_authentication();
  SequenceTracker sequences;
  std::int64_t now_ns = 0;
  std::span<const std::uint8_t> rest(data, size);
  do {
    const std::size_t n = next_datagram_size(rest);
    const auto bytes = std::as_bytes(rest.first(n));
    rest = rest.subspan(n);
    now_ns += kArrivalSpacingNs;
    const std::int64_t realtime_ns = kFuzzRealtimeNs + now_ns;

    // With authentication.
    const DatagramStatus authenticated =
        parse_reference_datagram(bytes, bounds, w.datagram, &auth, realtime_ns);
    FUZZ_CHECK(static_cast<int>(authenticated) < kDatagramStatusCount);
    FUZZ_CHECK(std::string_view(to_string(authenticated)) != "unknown");
    if (authenticated == DatagramStatus::kAccepted) {
      const ReferenceDatagram& d = w.datagram;
      FUZZ_CHECK(d.authenticated && d.version == kDatagramVersionAuthenticated);
      FUZZ_CHECK(d.key_id == kFuzzKeyId);
      const double age_s =
          (static_cast<double>(realtime_ns) - static_cast<double>(d.sent_unix_ns)) * 1e-9;
      FUZZ_CHECK(std::abs(age_s) <= auth.time_window_s * (1.0 + 1e-9));
      check_accepted(d, bytes, bounds, w);
    }

    // Without.
    const DatagramStatus status = parse_reference_datagram(bytes, bounds, w.datagram);
    FUZZ_CHECK(static_cast<int>(status) < kDatagramStatusCount);
    FUZZ_CHECK(std::string_view(to_string(status)) != "unknown");
    FUZZ_CHECK(status != DatagramStatus::kUnauthenticated &&
               status != DatagramStatus::kUnknownKey && status != DatagramStatus::kBadMac &&
               status != DatagramStatus::kOutsideTimeWindow);
    if (authenticated == DatagramStatus::kAccepted) FUZZ_CHECK(status == DatagramStatus::kAccepted);
    // The form checks come first: authentication does not change their verdict.
    if (status != DatagramStatus::kAccepted && status <= DatagramStatus::kBadReserved)
      FUZZ_CHECK(authenticated == status);
    if (status == DatagramStatus::kAccepted && w.datagram.version == kDatagramVersion)
      FUZZ_CHECK(authenticated == DatagramStatus::kUnauthenticated);
    if (status != DatagramStatus::kAccepted) continue;
    FUZZ_CHECK(!w.datagram.authenticated);
    check_accepted(w.datagram, bytes, bounds, w);
    // 32 senders for 16 slots: the least recently heard are replaced.
    const std::uint64_t sequence = w.datagram.sequence;
    const std::uint32_t address = 0x7F000001u + static_cast<std::uint32_t>(sequence >> 59);
    const std::uint16_t port = 47801;
    const bool would = sequences.would_accept(address, port, sequence, now_ns);
    FUZZ_CHECK(sequences.accept(address, port, sequence, now_ns) == would);
    // A replay is refused while the sender is remembered.
    if (would) FUZZ_CHECK(!sequences.would_accept(address, port, sequence, now_ns));
  } while (!rest.empty());
  return 0;
}

}  // namespace cablecue::fuzz
