#pragma once
/// @file
/// Helpers of the fuzz target bodies: reading typed values from the fuzzer's bytes (zeros once
/// the input is exhausted, so every input is a valid program) and FUZZ_CHECK.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <span>

namespace cablecue::fuzz {

/// Consumes the input front to back.
class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  [[nodiscard]] bool empty() const { return at_ >= size_; }
  [[nodiscard]] std::size_t remaining() const { return size_ - at_; }

  /// Up to `n` bytes (fewer at the end).
  std::span<const std::uint8_t> bytes(std::size_t n) {
    const std::size_t k = std::min(n, remaining());
    const std::span<const std::uint8_t> out(data_ + at_, k);
    at_ += k;
    return out;
  }
  /// A little-endian unsigned integer of sizeof(T) bytes (missing bytes are 0).
  template <class T>
  T take() {
    T v{};
    const auto b = bytes(sizeof(T));
    std::uint64_t u = 0;
    for (std::size_t i = 0; i < b.size(); ++i) u |= static_cast<std::uint64_t>(b[i]) << (8 * i);
    if constexpr (sizeof(T) == 8) {
      std::memcpy(&v, &u, 8);
    } else {
      v = static_cast<T>(u);
    }
    return v;
  }
  std::uint8_t u8() { return take<std::uint8_t>(); }
  std::uint16_t u16() { return take<std::uint16_t>(); }
  std::uint32_t u32() { return take<std::uint32_t>(); }
  /// Any bit pattern, NaN and infinities included.
  double f64() { return take<double>(); }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t at_ = 0;
};

[[noreturn]] inline void check_failed(const char* expression, const char* file, int line) {
  std::fprintf(stderr, "%s:%d: fuzz check failed: %s\n", file, line, expression);
  std::abort();
}

}  // namespace cablecue::fuzz

/// Aborts (a finding for libFuzzer, a crash for the regression test) when `condition` is false.
#define FUZZ_CHECK(condition)         \
  ((condition) ? static_cast<void>(0) \
               : ::cablecue::fuzz::check_failed(#condition, __FILE__, __LINE__))
