// Fuzz target: the UDP reference datagram parser (docs/interfaces.md), the per-sender sequence
// check and the resampling of what is accepted. The input is one datagram or several concatenated
// (each as long as its header's n says, the last one whatever is left), from senders chosen by the
// top byte of their sequence numbers and arriving 20 ms apart. Every datagram is either rejected
// with a status or parsed into finite, bounded samples that encode back to the same bytes.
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

// The bytes the next datagram of `bytes` occupies: its declared size when the header is
// readable and the rest is at least that long, else everything.
std::size_t next_datagram_size(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kDatagramHeaderBytes) return bytes.size();
  const int n = bytes[6] | (bytes[7] << 8);
  if (n < 1 || n > kDatagramMaxSamples) return bytes.size();
  return std::min(bytes.size(), datagram_size(n));
}

struct Workspace {
  ReferenceDatagram datagram;
  std::array<double, kSampleValues * kMaxReferenceColumns> grid{};
  std::array<std::byte, kDatagramMaxBytes> encoded{};
};

void check_accepted(const ReferenceDatagram& d, std::span<const std::byte> bytes,
                    const ReferenceBounds& bounds, Workspace& w) {
  FUZZ_CHECK(d.count >= 1 && d.count <= kDatagramMaxSamples);
  FUZZ_CHECK(bytes.size() == datagram_size(d.count));
  FUZZ_CHECK(std::isfinite(d.t0) && std::isfinite(d.dt));
  if (d.count > 1)
    FUZZ_CHECK(d.dt >= bounds.sample_spacing_min && d.dt <= bounds.sample_spacing_max);
  for (int k = 0; k < d.count; ++k)
    for (int i = 0; i < kSampleValues; ++i) {
      const double v = d.sample(k)[i];
      const double bound = i < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
      FUZZ_CHECK(std::isfinite(v) && std::abs(v) <= bound);
    }
  // Encoding what was parsed gives the same bytes (dt is not read when n = 1).
  const std::size_t n = encode_reference_datagram(
      d.sequence, d.t0, d.dt, std::span(d.values.data(), kSampleValues * d.count), d.count,
      w.encoded);
  FUZZ_CHECK(n == bytes.size());
  FUZZ_CHECK(std::memcmp(w.encoded.data(), bytes.data(), 24) == 0);
  FUZZ_CHECK(std::memcmp(w.encoded.data() + 32, bytes.data() + 32, n - 32) == 0);
  if (d.count > 1) FUZZ_CHECK(std::memcmp(w.encoded.data() + 24, bytes.data() + 24, 8) == 0);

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
  SequenceTracker sequences;
  std::int64_t now_ns = 0;
  std::span<const std::uint8_t> rest(data, size);
  do {
    const std::size_t n = next_datagram_size(rest);
    const auto bytes = std::as_bytes(rest.first(n));
    rest = rest.subspan(n);
    now_ns += kArrivalSpacingNs;
    const DatagramStatus status = parse_reference_datagram(bytes, bounds, w.datagram);
    FUZZ_CHECK(static_cast<int>(status) < kDatagramStatusCount);
    FUZZ_CHECK(std::string_view(to_string(status)) != "unknown");
    if (status != DatagramStatus::kAccepted) continue;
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
