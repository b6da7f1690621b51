// cablecue-send: streams a reference CSV (docs/interfaces.md) to cablecued's UDP reference input in
// real time, as a vehicle simulation would: one sample per datagram, or with --horizon N the next N
// samples spaced --dt apart (the predicted horizon), at --rate-hz. With --key-file and --key-id
// every datagram is version 2, signed (HMAC-SHA-256) with the time it is sent (CLOCK_REALTIME).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "cablecue/daemon/reference_datagram.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/formats/reference_csv.hpp"
#include "cablecue/platform/clock.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop.store(true);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cablecue;
  CLI::App app{
      "cablecue-send: stream a reference file to cablecued's UDP reference input in real "
      "time (one sample per datagram, or a predicted horizon of N samples)."};
  std::string file, address = "127.0.0.1";
  int port = daemon::kDefaultReferencePort;
  int horizon = 1;
  double rate_hz = 20.0, dt = 0.05, start_s = 0.0;
  bool loop = false, quiet = false;
  std::string key_file;
  std::uint32_t key_id = 0;
  app.add_option("file", file, "Reference CSV (t,f_x,f_y,f_z,omega_x,omega_y,omega_z)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--address", address, "Daemon's IPv4 address (default 127.0.0.1)");
  app.add_option(
         "--port", port,
         "Daemon's UDP port (default " + std::to_string(daemon::kDefaultReferencePort) + ")")
      ->check(CLI::Range(1, 65535));
  app.add_option("--horizon", horizon, "Samples per datagram: 1 (current) … 1000 (a horizon)")
      ->check(CLI::Range(1, daemon::kDatagramMaxSamples));
  app.add_option("--rate-hz", rate_hz, "Datagrams per second (default 20)")
      ->check(CLI::Range(0.1, 10000.0));
  app.add_option("--dt", dt, "Spacing of the horizon's samples, s (default 0.05)")
      ->check(CLI::Range(1e-3, 1.0));
  app.add_option("--start", start_s, "Start this many seconds into the file")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--loop", loop, "Start over at the end of the file");
  auto* key_option = app.add_option("--key-file", key_file,
                                    "Sign with the key of this file (64 hex digits, mode 0600): "
                                    "version 2 datagrams (docs/interfaces.md)");
  app.add_option("--key-id", key_id,
                 "Key id of the signed datagrams (daemon.reference."
                 "authentication.key_id)")
      ->needs(key_option);
  key_option->needs("--key-id");
  app.add_flag("--quiet", quiet, "No summary on stderr");
  CLI11_PARSE(app, argc, argv);

  formats::ReferenceSignal signal;
  std::string error;
  if (!formats::read_reference_csv(file, signal, error)) {
    std::fprintf(stderr, "cablecue-send: %s\n", error.c_str());
    return 1;
  }
  const bool sign = !key_file.empty();
  daemon::ReferenceKey key{};
  if (sign && !config::read_reference_key_file(key_file, key, error)) {
    std::fprintf(stderr, "cablecue-send: --key-file: %s\n", error.c_str());
    return 1;
  }
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, address.c_str(), &to.sin_addr) != 1) {
    std::fprintf(stderr, "cablecue-send: --address: expected an IPv4 address, got '%s'\n",
                 address.c_str());
    return 1;
  }
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    std::fprintf(stderr, "cablecue-send: socket: %s\n", std::strerror(errno));
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  const double t_first = signal.t.front(), t_last = signal.t.back();
  const double duration = t_last - t_first;
  const auto period_ns = static_cast<std::int64_t>(1e9 / rate_hz);
  std::vector<std::byte> bytes(daemon::authenticated_datagram_size(horizon));
  std::vector<double> values(static_cast<std::size_t>(6 * horizon));
  std::uint64_t sequence = 0, errors = 0;
  const std::int64_t start_ns = platform::monotonic_ns();
  for (std::int64_t k = 0; !g_stop.load(); ++k) {
    double t = start_s + static_cast<double>(k) / rate_hz;
    if (t > duration) {
      if (!loop) break;
      t = std::fmod(t, duration > 0.0 ? duration : 1.0);
    }
    const control::ReferenceHorizon h = formats::resample(signal, t_first + t, dt, horizon);
    std::copy(h.data(), h.data() + h.size(), values.begin());
    const double spacing = horizon > 1 ? dt : 0.0;
    ++sequence;
    const std::size_t size =
        sign ? daemon::encode_reference_datagram(sequence, t_first + t, spacing, values, horizon,
                                                 key, key_id, platform::realtime_ns(), bytes)
             : daemon::encode_reference_datagram(sequence, t_first + t, spacing, values, horizon,
                                                 bytes);
    if (sendto(fd, bytes.data(), size, 0, reinterpret_cast<const sockaddr*>(&to), sizeof(to)) !=
        static_cast<ssize_t>(size))
      ++errors;
    const timespec next = platform::to_timespec(start_ns + (k + 1) * period_ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR &&
           !g_stop.load()) {
    }
  }
  close(fd);
  if (!quiet)
    std::fprintf(stderr, "cablecue-send: %llu %sdatagrams of %d sample(s) to %s:%d, %llu failed\n",
                 static_cast<unsigned long long>(sequence), sign ? "signed " : "", horizon,
                 address.c_str(), port, static_cast<unsigned long long>(errors));
  return errors == 0 ? 0 : 1;
}
