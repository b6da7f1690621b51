// libFuzzer target: the UDP reference datagram parser (DESIGN §12) and the resampling of what
// it accepts. Any input must be either rejected with a status or parsed into finite, bounded
// samples; nothing may crash, read out of bounds or be undefined (run with ASan+UBSan).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <span>

#include "cablecue/daemon/reference_datagram.hpp"
#include "cablecue/daemon/reference_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cablecue::daemon;
  static const auto datagram = std::make_unique<ReferenceDatagram>();
  static const auto grid = std::make_unique<double[]>(kSampleValues * kMaxReferenceColumns);
  static SequenceTracker sequences;
  static std::int64_t now_ns = 0;
  const ReferenceBounds bounds;
  const auto bytes = std::as_bytes(std::span(data, size));
  const DatagramStatus status = parse_reference_datagram(bytes, bounds, *datagram);
  if (status != DatagramStatus::kAccepted) return 0;
  // What is accepted must respect the contract the cycle thread relies on.
  if (datagram->count < 1 || datagram->count > kDatagramMaxSamples) std::abort();
  if (size != datagram_size(datagram->count)) std::abort();
  for (int k = 0; k < datagram->count; ++k)
    for (int i = 0; i < kSampleValues; ++i) {
      const double v = datagram->sample(k)[i];
      const double bound = i < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
      if (!std::isfinite(v) || std::abs(v) > bound) std::abort();
    }
  sequences.accept(0x7F000001, 1, datagram->sequence, now_ns += 1'000'000);
  const int columns = resample_onto_grid(*datagram, 0.05, grid.get(), kMaxReferenceColumns);
  if (columns < 1 || columns > kMaxReferenceColumns) std::abort();
  for (int j = 0; j < kSampleValues * columns; ++j)
    if (!std::isfinite(grid[static_cast<std::size_t>(j)])) std::abort();
  return 0;
}
