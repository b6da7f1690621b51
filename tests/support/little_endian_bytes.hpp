#pragma once
/// @file
/// Little-endian bytes written field by field, for tests that check an encoder against bytes
/// built independently of it (the reference datagram, its signed trailer).

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace cablecue::testing {

struct LittleEndianBytes {
  std::vector<std::byte> b;
  /// The low `n` bytes of `v`, least significant first.
  void u(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b.push_back(static_cast<std::byte>((v >> (8 * i)) & 0xFF));
  }
  void f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    u(bits, 8);
  }
  /// Bytes written as hexadecimal digits ("a0ff…").
  void hex(const char* text) {
    for (std::size_t i = 0; text[i] != '\0'; i += 2)
      b.push_back(static_cast<std::byte>(std::stoul(std::string(text + i, 2), nullptr, 16)));
  }
};

}  // namespace cablecue::testing
