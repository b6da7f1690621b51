#include "cablecue/config/telemetry_settings.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <cmath>

namespace cablecue::config {

std::string validate(const TelemetrySettings& s) {
  if (s.ring_capacity < 2 || s.ring_capacity > (1u << 20))
    return "ring_capacity: expected 2 ... 1048576, got " + std::to_string(s.ring_capacity);
  if (s.log_enabled) {
    if (s.directory.empty()) return "directory: expected a path";
    if (s.file_prefix.empty() || s.file_prefix.find('/') != std::string::npos)
      return "file_prefix: expected a file name without '/', got '" + s.file_prefix + "'";
    if (s.max_file_bytes < 4096)
      return "max_file_bytes: expected >= 4096, got " + std::to_string(s.max_file_bytes);
    if (s.max_files < 0) return "max_files: expected >= 0, got " + std::to_string(s.max_files);
  }
  if (!(std::isfinite(s.flush_interval_s) && s.flush_interval_s > 0.0))
    return "flush_interval_s: expected a finite number > 0";
  if (!(std::isfinite(s.poll_interval_s) && s.poll_interval_s > 0.0 && s.poll_interval_s <= 1.0))
    return "poll_interval_s: expected a number in (0, 1]";
  if (s.stream_enabled) {
    in_addr a{};
    if (inet_pton(AF_INET, s.stream_address.c_str(), &a) != 1)
      return "stream_address: expected an IPv4 address, got '" + s.stream_address + "'";
    if (s.stream_port == 0) return "stream_port: expected 1 ... 65535";
    if (s.stream_every < 1)
      return "stream_every: expected >= 1, got " + std::to_string(s.stream_every);
  }
  return {};
}

}  // namespace cablecue::config
