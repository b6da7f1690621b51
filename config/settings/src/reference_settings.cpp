#include "cablecue/config/reference_settings.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <algorithm>
#include <cmath>

namespace cablecue::config {

namespace {

std::string positive_error(const char* key, double value) {
  if (std::isfinite(value) && value > 0.0) return {};
  return std::string(key) + ": expected a finite number > 0, got " + std::to_string(value);
}

}  // namespace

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
