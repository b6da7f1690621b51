#pragma once
/// @file
/// Settings of the daemon's reference input (config key `daemon.reference`): where the
/// reference comes from (UDP datagrams or a playback file), the bounds its values must respect,
/// the UDP input's socket and rate limit, and the shaper's fades. The daemon's reference input
/// and shaper act on them (daemon/reference_input.hpp); they live in the config layer so that the
/// loader depends on nothing of the daemon. `read_reference_file` is the one check of a playback
/// file's content, used by the loader (at --check-config) and by the daemon's playback.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "cablecue/formats/reference_csv.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::config {

inline constexpr std::uint16_t kDefaultReferencePort = 47800;
/// Capacity of a published reference on the controller grid (N + 1 for N = 1000).
inline constexpr int kMaxReferenceColumns = 1001;

/// Bounds a reference's values must respect (config: `daemon.reference`, flat keys).
struct ReferenceBounds {
  double specific_force_max = 50.0;    ///< |f_i| ≤ this, m/s²
  double angular_velocity_max = 10.0;  ///< |ω_i| ≤ this, rad/s
  double sample_spacing_min = 1e-3;    ///< dt ≥ this when n > 1, s
  double sample_spacing_max = 1.0;     ///< dt ≤ this when n > 1, s

  /// True when every bound is finite and positive and min ≤ max.
  bool is_valid() const;
};

/// Bytes of the shared key of authenticated datagrams (HMAC-SHA-256, docs/interfaces.md).
inline constexpr std::size_t kReferenceKeyBytes = 32;
/// Allowed `time_window_s` of ReferenceAuthentication, s.
inline constexpr double kReferenceTimeWindowMin = 0.05;
inline constexpr double kReferenceTimeWindowMax = 10.0;

/// Authentication of reference datagrams (config: `daemon.reference.authentication`; restart
/// only). With `enabled`, only version-2 datagrams signed with `key` under `key_id`, sent within
/// `time_window_s` of the receiver's CLOCK_REALTIME, are accepted. The loader reads `key` from
/// the key file; it is never logged, formatted or reported.
struct ReferenceAuthentication {
  bool enabled = false;
  std::uint32_t key_id = 0;  ///< the one key id accepted
  std::array<unsigned char, kReferenceKeyBytes> key{};
  double time_window_s = 1.0;  ///< |receiver's realtime − sent_unix_ns| ≤ this, s
};

/// Settings of the UDP reference input (config: `daemon.reference`).
struct ReferenceInputSettings {
  std::string address = "127.0.0.1";           ///< IPv4 address to bind
  std::uint16_t port = kDefaultReferencePort;  ///< 0: any free port (tests)
  /// Senders allowed: IPv4 addresses, optionally with a prefix ("10.0.0.0/24"). Empty: none.
  std::vector<std::string> allowed_senders{"127.0.0.1"};
  /// Per sender (IPv4 address and port): datagrams/s accepted on average (token bucket), so a
  /// flood from one sender never starves another.
  double rate_limit_hz = 200.0;
  double rate_burst = 20.0;            ///< per sender: datagrams accepted at once above the average
  double sample_time = 0.05;           ///< controller grid T, s
  double stale_timeout = 0.2;          ///< reference older than this is stale, s
  double sequence_forget_after = 1.0;  ///< a sender silent this long may restart its sequence, s
  /// The sender that owns a run's reference session: "" (the first sender of a valid datagram
  /// after the run starts) or "a.b.c.d:port" (only this one, for every run).
  std::string session_sender;
  /// A run's session ends when its sender has been silent this long (≥ stale_timeout), s; the
  /// next valid sender then takes it. Not with a fixed `session_sender`.
  double session_timeout = 1.0;
  int receive_buffer_bytes = 1 << 20;  ///< SO_RCVBUF
  ReferenceBounds bounds;
  ReferenceAuthentication authentication;
};

/// Empty when valid, else what is wrong ("rate_limit_hz: expected a finite number > 0, got
/// 0.000000").
std::string validate(const ReferenceInputSettings& settings);

/// Parses an IPv4 address with an optional prefix ("10.0.0.0/24"; none: /32) into the network
/// address and mask (host byte order, the address masked). False when it is not one.
bool parse_ipv4_network(const std::string& text, std::uint32_t& address, std::uint32_t& mask);

/// Parses "a.b.c.d:port" (port 1 … 65535) into the address and port (host byte order). False
/// when it is not one.
bool parse_ipv4_endpoint(const std::string& text, std::uint32_t& address, std::uint16_t& port);

/// Settings of the reference shaper (config: `daemon.reference`).
struct ReferenceShaperSettings {
  double sample_time = 0.05;  ///< T, s
  double fade_time = 2.0;     ///< duration of a full fade in or out, s (0: switch at once)
  int horizon_columns = 41;   ///< columns produced: N + 1
  int history_columns = 1;    ///< past samples kept, the current one included (predictors)
  /// The rest output the shaper fades to (the daemon passes the machine's `rest_output`).
  Vector6 neutral = rest_output(MachineParameters{}.gravity);
};

/// Empty when valid, else what is wrong.
std::string validate(const ReferenceShaperSettings& settings);

/// Where the reference the controller tracks comes from.
enum class ReferenceSourceKind : std::uint8_t {
  kUdp,       ///< datagrams of docs/interfaces.md (the daemon's ReferenceInput)
  kPlayback,  ///< a reference CSV file played by the daemon (ReferencePlayback)
};

/// "udp", "playback" (the names of the config key `daemon.reference.source`).
inline const char* to_string(ReferenceSourceKind kind) {
  switch (kind) {
    case ReferenceSourceKind::kUdp:
      return "udp";
    case ReferenceSourceKind::kPlayback:
      return "playback";
  }
  return "?";
}

/// Config key `daemon.reference`: the source and its settings, and the fades.
struct ReferenceSettings {
  ReferenceSourceKind source = ReferenceSourceKind::kUdp;
  /// The UDP input; `input.sample_time` is not a key: the loader sets it to
  /// controller.sample_time.
  ReferenceInputSettings input;
  double fade_time = 2.0;  ///< s, ReferenceShaperSettings::fade_time
  /// Reference CSV file; required when source = playback. The loader resolves a relative name
  /// against the directory of the file that sets it and checks that it is readable.
  std::filesystem::path playback_file;
  bool playback_loop = false;  ///< start again at the end instead of holding the last sample
  /// The file `input.authentication.key` was read from (absolute; empty: none). The loader
  /// requires it when authentication is enabled.
  std::filesystem::path authentication_key_file;
};

/// Reads a key file: exactly 64 hexadecimal digits (the 32-byte key), optionally followed by one
/// newline, in a regular file that gives no access to group or others (mode & 077 = 0). False
/// with `error` ("expected ..., got ...", never the key's digits) on failure; `key` is written
/// only on success.
bool read_reference_key_file(const std::filesystem::path& path,
                             std::array<unsigned char, kReferenceKeyBytes>& key,
                             std::string& error);

/// Reads the reference CSV `path` into `signal` and checks every sample against `bounds`
/// (|f_i| ≤ specific_force_max, |ω_i| ≤ angular_velocity_max). False with `error`
/// ("FILE:LINE: ..." or "FILE: sample at t = ...") on failure.
bool read_reference_file(const std::filesystem::path& path, const ReferenceBounds& bounds,
                         formats::ReferenceSignal& signal, std::string& error);

}  // namespace cablecue::config
