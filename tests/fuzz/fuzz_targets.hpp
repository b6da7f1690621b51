#pragma once
/// @file
/// Bodies of the libFuzzer targets (tests/fuzz). Each is called by its libFuzzer program
/// (fuzz_main.cpp) and by test_fuzz_regressions, which replays every file of the seed corpora
/// and of the crash regressions in every build. A body returns 0 (libFuzzer's convention) and
/// aborts with a message (FUZZ_CHECK) when the code under test breaks its contract; crashes,
/// leaks and undefined behaviour are the sanitizers' to report.

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace cablecue::fuzz {

/// The CANopen master's receive path on a fake bus (frames, cycles, SDO transfers, commands)
/// and the raw CANopen / CiA 402 / SocketCAN decoders.
int fuzz_can_frames(const std::uint8_t* data, std::size_t size);
/// parse_reference_datagram on one or more concatenated datagrams, with authentication off and
/// on, the per-sender sequence check and resample_onto_grid of what is accepted.
int fuzz_reference_datagram(const std::uint8_t* data, std::size_t size);
/// load_configuration on the input written as one YAML file (beside copies of the shipped
/// configuration files, which it may include).
int fuzz_config_loader(const std::uint8_t* data, std::size_t size);
/// parse_command_request and the reply formatting and parsing of the command socket.
int fuzz_command_request(const std::uint8_t* data, std::size_t size);

/// One fuzz target by name.
struct FuzzTarget {
  std::string_view name;
  int (*body)(const std::uint8_t*, std::size_t);
};
/// Every target, by the names of their corpus directories.
inline constexpr FuzzTarget kFuzzTargets[] = {
    {"fuzz_can_frames", fuzz_can_frames},
    {"fuzz_reference_datagram", fuzz_reference_datagram},
    {"fuzz_config_loader", fuzz_config_loader},
    {"fuzz_command_request", fuzz_command_request},
};

}  // namespace cablecue::fuzz
