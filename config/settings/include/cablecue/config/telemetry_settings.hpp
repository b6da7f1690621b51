#pragma once
/// @file
/// Settings of the daemon's telemetry writer (config key `daemon.telemetry`): the ring, the log
/// files and their rotation, and the UDP JSON stream. The writer acts on them
/// (daemon/telemetry.hpp); they live in the config layer so that the loader depends on nothing
/// of the daemon.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace cablecue::config {

enum class TelemetryFormat : std::uint8_t { kCsv, kBinary };

/// Settings of the telemetry writer (config: `daemon.telemetry`).
struct TelemetrySettings {
  std::size_t ring_capacity = 4096;  ///< records (≈ 3.4 min at 20 Hz)
  bool log_enabled = true;
  std::filesystem::path directory = "/var/log/cablecue";
  std::string file_prefix = "telemetry";
  TelemetryFormat format = TelemetryFormat::kCsv;
  std::uint64_t max_file_bytes = 64ull << 20;  ///< rotate when a file would exceed this
  int max_files = 10;                          ///< files of this run kept (oldest deleted), 0: all
  double flush_interval_s = 1.0;               ///< write buffered rows at least this often
  double poll_interval_s = 0.01;               ///< writer's sleep when the ring is empty
  bool stream_enabled = false;                 ///< UDP JSON stream
  std::string stream_address = "127.0.0.1";
  std::uint16_t stream_port = 9870;
  int stream_every = 1;  ///< stream every k-th record
};

/// Empty when valid, else what is wrong.
std::string validate(const TelemetrySettings& settings);

}  // namespace cablecue::config
