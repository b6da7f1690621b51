// cablecue-sim: eight emulated CiA 402 winch drives around the high-fidelity plant, in real time
// on SocketCAN or on the unix link (the simulator is then the hub). Machine, plant and CAN
// settings come from the configuration (--config); --iface, --unix and --rpdo-timeout-ms override.
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/drivers/socketcan_bus.hpp"
#include "cablecue/drivers/unix_link_bus.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/plant/plant_settings.hpp"
#include "drive_simulator.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop = true;
}

// "@name" is an abstract socket (no file: works on any file system, also under UML's hostfs).
socklen_t unix_address(const std::string& path, sockaddr_un& addr) {
  std::memset(&addr, 0, sizeof addr);
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) return 0;
  std::memcpy(addr.sun_path, path.c_str(), path.size());
  if (path[0] == '@') addr.sun_path[0] = '\0';
  return static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + path.size());
}

int open_control_socket(const std::string& path) {
  sockaddr_un addr;
  const socklen_t len = unix_address(path, addr);
  if (len == 0) return -1;
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (path[0] != '@') unlink(path.c_str());
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), len) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Client mode: send one command, print the reply.
int send_command(const std::string& path, const std::string& command) {
  sockaddr_un server;
  const socklen_t server_len = unix_address(path, server);
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (server_len == 0 || fd < 0) return 2;
  sockaddr_un self;
  const std::string self_path = "@cablecue-sim-client-" + std::to_string(getpid());
  const socklen_t self_len = unix_address(self_path, self);
  if (bind(fd, reinterpret_cast<sockaddr*>(&self), self_len) != 0 ||
      sendto(fd, command.data(), command.size(), 0, reinterpret_cast<sockaddr*>(&server),
             server_len) < 0) {
    std::cerr << "cablecue-sim: cannot reach " << path << ": " << std::strerror(errno) << '\n';
    close(fd);
    return 2;
  }
  pollfd pfd{fd, POLLIN, 0};
  std::array<char, 1024> reply{};
  if (poll(&pfd, 1, 2000) <= 0) {
    std::cerr << "cablecue-sim: no reply\n";
    close(fd);
    return 2;
  }
  const ssize_t n = recv(fd, reply.data(), reply.size() - 1, 0);
  close(fd);
  if (n <= 0) return 2;
  std::cout << std::string(reply.data(), static_cast<std::size_t>(n)) << '\n';
  return std::strncmp(reply.data(), "ok", 2) == 0 ? 0 : 1;
}

struct Scheduled {
  double t_s;
  std::string command;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cablecue-sim: emulated CiA 402 winch drives with the CVODES plant"};
  std::string iface;
  std::string unix_path;
  std::string control_path;
  std::string record_path;
  std::string stats_path;
  std::string ready_path;
  std::string client_command;
  double duration = 0.0;
  double loss = 0.0;
  std::uint32_t loss_max_run = 0;
  double delay_ms = 0.0;
  std::vector<std::string> at;
  std::string config_file;
  cablecue::sim::SimulatorOptions options;
  app.add_option("--config", config_file, cablecue::config::config_option_help());
  app.add_option("--iface", iface,
                 "SocketCAN interface (e.g. vcan0); default: can.interface when can.backend is "
                 "socketcan");
  app.add_option("--unix", unix_path,
                 "serve the unix link at this path (hub); default: can.unix_link_path when "
                 "can.backend is unix_link");
  app.add_option("--control", control_path, "control socket (unix datagram, @name = abstract)");
  app.add_option("--record", record_path, "CSV of the plant's true state");
  app.add_option("--stats", stats_path, "key=value statistics written at exit");
  app.add_option("--ready-file", ready_path, "file created once the drives are powered on");
  app.add_option("--duration", duration, "stop after this many seconds (0: until SIGTERM)");
  app.add_option("--loss", loss, "probability that a frame the drives send is lost")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--loss-max-run", loss_max_run,
                 "at most this many frames of one COB-ID lost in a row (0: unbounded)")
      ->check(CLI::Range(0u, 1000u));
  app.add_option("--delay-ms", delay_ms, "added delay of every frame the drives send")
      ->check(CLI::Range(0.0, 10000.0));
  app.add_option("--at", at, "'T:command' runs a control command T s after start (repeatable)");
  app.add_option("--seed", options.seed, "seed of the loss generator");
  int rpdo_timeout_ms = 250;
  const CLI::Option* rpdo_timeout_option =
      app.add_option("--rpdo-timeout-ms", rpdo_timeout_ms,
                     "quick stop when no RPDO arrives this long while enabled (default: "
                     "can.drive_rpdo_timeout_ms)")
          ->check(CLI::Range(10, 60000));
  app.add_option("--step", options.step_s, "plant step between bus events, s")
      ->check(CLI::Range(1e-4, 0.02));
  app.add_option("--command", client_command,
                 "client mode: send this command to --control and print the reply");
  CLI11_PARSE(app, argc, argv);

  if (!client_command.empty()) {
    if (control_path.empty()) {
      std::cerr << "cablecue-sim: --command needs --control\n";
      return 2;
    }
    return send_command(control_path, client_command);
  }
  if (!iface.empty() && !unix_path.empty()) {
    std::cerr << "cablecue-sim: give at most one of --iface and --unix\n";
    return 2;
  }
  const auto config_path = cablecue::config::resolve_config_path(config_file);
  const auto loaded = cablecue::config::load_configuration(config_path);
  if (!loaded) {
    std::cerr << loaded.error_text();
    return 1;
  }
  const cablecue::config::Configuration& config = loaded.value();
  std::cerr << cablecue::config::format_errors(config.warnings);
  cablecue::drivers::CanSettings can = config.can;
  if (iface.empty() && unix_path.empty()) {
    if (can.backend == cablecue::drivers::CanBackend::kSocketCan) {
      iface = can.interface;
    } else {
      unix_path = can.unix_link_path;
    }
  }
  if (rpdo_timeout_option->count() > 0) {
    can.drive_rpdo_timeout_ms = static_cast<std::uint16_t>(rpdo_timeout_ms);
  }
  std::vector<Scheduled> schedule;
  for (const auto& s : at) {
    const auto colon = s.find(':');
    if (colon == std::string::npos) {
      std::cerr << "cablecue-sim: --at expects T:command, got '" << s << "'\n";
      return 2;
    }
    char* end = nullptr;
    const std::string time_text = s.substr(0, colon);
    const double t = std::strtod(time_text.c_str(), &end);
    if (end == time_text.c_str() || *end != '\0' || !std::isfinite(t) || t < 0.0) {
      std::cerr << "cablecue-sim: --at expects T:command with T >= 0 s, got '" << s << "'\n";
      return 2;
    }
    schedule.push_back({t, s.substr(colon + 1)});
  }

  cablecue::drivers::SocketCanBus socketcan;
  cablecue::drivers::UnixLinkHub hub;
  cablecue::drivers::CanBus* bus = nullptr;
  if (!iface.empty()) {
    std::vector<std::uint32_t> ids;
    for (std::uint8_t node : can.node_ids)
      for (std::uint32_t id : cablecue::drivers::drive_receive_ids(can, node)) ids.push_back(id);
    const auto status = socketcan.open(iface, ids);
    if (status != cablecue::drivers::OpenStatus::kOk) {
      std::cerr << "cablecue-sim: " << iface << ": " << to_string(status) << " ("
                << std::strerror(socketcan.os_error()) << ")\n";
      return 1;
    }
    bus = &socketcan;
  } else {
    if (hub.open(unix_path) != cablecue::drivers::OpenStatus::kOk) {
      std::cerr << "cablecue-sim: cannot listen on " << unix_path << '\n';
      return 1;
    }
    bus = &hub;
  }

  std::unique_ptr<cablecue::sim::DriveSimulator> sim;
  try {
    sim = std::make_unique<cablecue::sim::DriveSimulator>(*bus, can, config.machine, config.plant,
                                                          options);
  } catch (const std::exception& e) {
    std::cerr << "cablecue-sim: plant set-up failed: " << e.what() << '\n';
    return 1;
  }
  sim->impaired().set_loss_probability(loss, loss_max_run);
  sim->impaired().set_delay_ns(static_cast<std::int64_t>(delay_ms * 1e6));
  if (!record_path.empty() && !sim->open_record(record_path)) {
    std::cerr << "cablecue-sim: cannot write " << record_path << '\n';
    return 1;
  }
  const int control_fd = control_path.empty() ? -1 : open_control_socket(control_path);
  if (!control_path.empty() && control_fd < 0) {
    std::cerr << "cablecue-sim: cannot bind control socket " << control_path << '\n';
    return 1;
  }
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);

  const std::int64_t start = bus->now_ns();
  sim->start(start);
  if (!ready_path.empty()) std::ofstream(ready_path) << "ready\n";
  std::array<cablecue::drivers::CanFrame, 64> frames;
  std::array<char, 512> text{};
  std::size_t next_scheduled = 0;
  std::int64_t next_control_poll = start;
  while (!g_stop) {
    std::int64_t now = bus->now_ns();
    if (duration > 0.0 && now - start >= static_cast<std::int64_t>(duration * 1e9)) break;
    const std::size_t n = bus->receive(sim->next_wakeup(), frames);
    now = bus->now_ns();
    for (std::size_t i = 0; i < n; ++i) sim->handle(frames[i], now);
    sim->tick(now);
    while (next_scheduled < schedule.size() &&
           now - start >= static_cast<std::int64_t>(schedule[next_scheduled].t_s * 1e9)) {
      const std::string reply = sim->command(schedule[next_scheduled].command, now);
      std::cerr << "cablecue-sim: at " << schedule[next_scheduled].t_s << " s '"
                << schedule[next_scheduled].command << "': " << reply << '\n';
      ++next_scheduled;
    }
    if (control_fd >= 0 && now >= next_control_poll) {
      next_control_poll = now + 10'000'000;  // every 10 ms: system calls are dear under UML
      sockaddr_un peer{};
      socklen_t peer_len = sizeof peer;
      const ssize_t got = recvfrom(control_fd, text.data(), text.size() - 1, MSG_DONTWAIT,
                                   reinterpret_cast<sockaddr*>(&peer), &peer_len);
      if (got > 0) {
        std::string line(text.data(), static_cast<std::size_t>(got));
        while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
        const std::string reply = line == "quit" ? (g_stop = true, "ok") : sim->command(line, now);
        if (peer_len > offsetof(sockaddr_un, sun_path))
          (void)sendto(control_fd, reply.data(), reply.size(), MSG_DONTWAIT,
                       reinterpret_cast<sockaddr*>(&peer), peer_len);
      }
    }
  }
  if (!stats_path.empty()) {
    std::ofstream out(stats_path);
    sim->write_statistics(out);
  }
  if (control_fd >= 0) {
    close(control_fd);
    if (control_path[0] != '@') unlink(control_path.c_str());
  }
  return sim->last_plant_status() == cablecue::plant::PlantStatus::kOk ? 0 : 3;
}
