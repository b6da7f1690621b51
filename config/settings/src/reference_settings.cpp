#include "cablecue/config/reference_settings.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace cablecue::config {

namespace {

std::string positive_error(const char* key, double value) {
  if (std::isfinite(value) && value > 0.0) return {};
  return std::string(key) + ": expected a finite number > 0, got " + std::to_string(value);
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

/// Reads until `capacity` bytes or the end of the file; -1 (errno set) on a read error.
ssize_t read_at_most(int fd, char* out, std::size_t capacity) {
  std::size_t got = 0;
  while (got < capacity) {
    const ssize_t n = ::read(fd, out + got, capacity - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return -1;
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  return static_cast<ssize_t>(got);
}

std::string octal_mode(unsigned mode) {
  char text[16];
  std::snprintf(text, sizeof text, "%04o", mode);
  return text;
}

}  // namespace

bool read_reference_key_file(const std::filesystem::path& path,
                             std::array<unsigned char, kReferenceKeyBytes>& key,
                             std::string& error) {
  constexpr std::size_t kDigits = 2 * kReferenceKeyBytes;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) {
    error =
        "expected a readable key file, got " + path.string() + " (" + std::strerror(errno) + ")";
    return false;
  }
  // The checks and the read on the one open file (no race with a rename in between).
  struct stat st {};
  std::array<char, kDigits + 2> text{};  // one byte more than the longest valid file
  ssize_t size = -1;
  if (::fstat(fd, &st) != 0) {
    error =
        "expected a readable key file, got " + path.string() + " (" + std::strerror(errno) + ")";
  } else if (!S_ISREG(st.st_mode)) {
    error = "expected a regular key file, got " + path.string() + " (not a regular file)";
  } else if ((st.st_mode & 077) != 0) {
    error = "expected a key file readable only by its owner (mode 0600 or 0400), got " +
            octal_mode(st.st_mode & 07777) + " (" + path.string() + ")";
  } else {
    size = read_at_most(fd, text.data(), text.size());
    if (size < 0)
      error =
          "expected a readable key file, got " + path.string() + " (" + std::strerror(errno) + ")";
  }
  ::close(fd);
  if (size < 0) return false;

  // Never quote the content: it is (close to) the key.
  const auto bytes = static_cast<std::size_t>(size);
  const std::string what =
      "expected 64 hexadecimal digits (a 32-byte key) and an optional newline in " + path.string() +
      ", got ";
  const bool newline = bytes == kDigits + 1 && text[kDigits] == '\n';
  if (bytes != kDigits && !newline) {
    error = what + (bytes > kDigits + 1 ? "more than 65 bytes" : std::to_string(bytes) + " bytes");
    return false;
  }
  std::array<unsigned char, kReferenceKeyBytes> parsed{};
  unsigned any = 0;
  for (std::size_t i = 0; i < kDigits; ++i) {
    const int d = hex_digit(text[i]);
    if (d < 0) {
      error = what + "a character that is not a hexadecimal digit at offset " + std::to_string(i);
      return false;
    }
    parsed[i / 2] = static_cast<unsigned char>(parsed[i / 2] | (d << (i % 2 == 0 ? 4 : 0)));
    any |= static_cast<unsigned>(d);
  }
  if (any == 0) {
    error = what + "a key of zeros (make a random one: openssl rand -hex 32)";
    return false;
  }
  key = parsed;
  return true;
}

bool ReferenceBounds::is_valid() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  return positive(specific_force_max) && positive(angular_velocity_max) &&
         positive(sample_spacing_min) && positive(sample_spacing_max) &&
         sample_spacing_min <= sample_spacing_max;
}

bool parse_ipv4_network(const std::string& text, std::uint32_t& address, std::uint32_t& mask) {
  const auto slash = text.find('/');
  const std::string host = text.substr(0, slash);
  int prefix = 32;
  if (slash != std::string::npos) {
    const std::string p = text.substr(slash + 1);
    if (p.empty() || p.size() > 2 ||
        !std::all_of(p.begin(), p.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return false;
    prefix = std::stoi(p);
    if (prefix > 32) return false;
  }
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) != 1) return false;
  mask = prefix == 0 ? 0u : ~std::uint32_t{0} << (32 - prefix);
  address = ntohl(a.s_addr) & mask;
  return true;
}

bool parse_ipv4_endpoint(const std::string& text, std::uint32_t& address, std::uint16_t& port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return false;
  const std::string p = text.substr(colon + 1);
  if (p.empty() || p.size() > 5 ||
      !std::all_of(p.begin(), p.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return false;
  const int number = std::stoi(p);
  if (number < 1 || number > 65535) return false;
  in_addr a{};
  if (inet_pton(AF_INET, text.substr(0, colon).c_str(), &a) != 1) return false;
  address = ntohl(a.s_addr);
  port = static_cast<std::uint16_t>(number);
  return true;
}

std::string validate(const ReferenceInputSettings& s) {
  in_addr a{};
  if (inet_pton(AF_INET, s.address.c_str(), &a) != 1)
    return "address: expected an IPv4 address, got '" + s.address + "'";
  for (const auto& sender : s.allowed_senders) {
    std::uint32_t address = 0, mask = 0;
    if (!parse_ipv4_network(sender, address, mask))
      return "allowed_senders: expected IPv4 addresses (optionally /prefix), got '" + sender + "'";
  }
  for (const auto& e : {positive_error("rate_limit_hz", s.rate_limit_hz),
                        positive_error("sample_time", s.sample_time),
                        positive_error("stale_timeout", s.stale_timeout)})
    if (!e.empty()) return e;
  if (!(std::isfinite(s.rate_burst) && s.rate_burst >= 1.0))
    return "rate_burst: expected a finite number >= 1, got " + std::to_string(s.rate_burst);
  if (!(std::isfinite(s.sequence_forget_after) && s.sequence_forget_after >= 0.0))
    return "sequence_forget_after: expected a finite number >= 0, got " +
           std::to_string(s.sequence_forget_after);
  if (!s.session_sender.empty()) {
    std::uint32_t address = 0;
    std::uint16_t port = 0;
    if (!parse_ipv4_endpoint(s.session_sender, address, port))
      return "session_sender: expected \"\" or a.b.c.d:port, got '" + s.session_sender + "'";
  }
  if (!(std::isfinite(s.session_timeout) && s.session_timeout >= s.stale_timeout))
    return "session_timeout: expected a finite number >= stale_timeout (" +
           std::to_string(s.stale_timeout) + "), got " + std::to_string(s.session_timeout);
  if (s.receive_buffer_bytes < 0)
    return "receive_buffer_bytes: expected >= 0, got " + std::to_string(s.receive_buffer_bytes);
  if (!s.bounds.is_valid())
    return "bounds: expected finite positive bounds with sample_spacing_min <= sample_spacing_max";
  const ReferenceAuthentication& auth = s.authentication;
  if (auth.enabled && !(auth.time_window_s >= kReferenceTimeWindowMin &&
                        auth.time_window_s <= kReferenceTimeWindowMax))
    return "authentication.time_window_s: expected a number in [0.05, 10], got " +
           std::to_string(auth.time_window_s);
  if (auth.enabled &&
      std::all_of(auth.key.begin(), auth.key.end(), [](unsigned char b) { return b == 0; }))
    return "authentication: expected a key (from key_file), got none";
  return {};
}

std::string validate(const ReferenceShaperSettings& s) {
  if (!(std::isfinite(s.sample_time) && s.sample_time > 0.0))
    return "sample_time: expected a finite number > 0, got " + std::to_string(s.sample_time);
  if (!(std::isfinite(s.fade_time) && s.fade_time >= 0.0))
    return "fade_time: expected a finite number >= 0, got " + std::to_string(s.fade_time);
  if (s.horizon_columns < 1 || s.horizon_columns > kMaxReferenceColumns)
    return "horizon_columns: expected 1 ... " + std::to_string(kMaxReferenceColumns) + ", got " +
           std::to_string(s.horizon_columns);
  if (s.history_columns < 1)
    return "history_columns: expected >= 1, got " + std::to_string(s.history_columns);
  if (!s.neutral.allFinite()) return "neutral: expected finite values";
  return {};
}

bool read_reference_file(const std::filesystem::path& path, const ReferenceBounds& bounds,
                         formats::ReferenceSignal& signal, std::string& error) {
  if (!formats::read_reference_csv(path, signal, error)) return false;
  for (Eigen::Index k = 0; k < signal.y.cols(); ++k) {
    for (int i = 0; i < kNy; ++i) {
      const double bound = i < 3 ? bounds.specific_force_max : bounds.angular_velocity_max;
      if (std::abs(signal.y(i, k)) > bound) {
        error = path.string() + ": sample at t = " + std::to_string(signal.t[k]) +
                ": expected |value| <= " + std::to_string(bound) + ", got " +
                std::to_string(signal.y(i, k));
        return false;
      }
    }
  }
  return true;
}

}  // namespace cablecue::config
