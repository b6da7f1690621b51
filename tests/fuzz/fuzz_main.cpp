// The libFuzzer entry point of one target: CABLECUE_FUZZ_BODY names its body (fuzz_targets.hpp).
#include <cstddef>
#include <cstdint>

#include "fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cablecue::fuzz::CABLECUE_FUZZ_BODY(data, size);
}
