// cablecued: the real-time motion-cueing daemon (docs/architecture.md). The main thread owns the
// signals (SIGTERM/SIGINT → safe stop, then exit; SIGHUP → reload) through a signalfd; every other
// thread has them blocked.
#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/daemon/daemon.hpp"
#include "cablecue/daemon/journal.hpp"

namespace {

spdlog::level::level_enum spdlog_level(cablecue::config::LogLevel level) {
  using cablecue::config::LogLevel;
  switch (level) {
    case LogLevel::kTrace:
      return spdlog::level::trace;
    case LogLevel::kDebug:
      return spdlog::level::debug;
    case LogLevel::kInfo:
      return spdlog::level::info;
    case LogLevel::kWarning:
      return spdlog::level::warn;
    case LogLevel::kError:
      return spdlog::level::err;
    case LogLevel::kCritical:
      return spdlog::level::critical;
  }
  return spdlog::level::info;
}

// Journal when started by systemd (it sets JOURNAL_STREAM / INVOCATION_ID), with structured
// fields (daemon/journal.hpp); console otherwise. At daemon.log_level and above.
void set_up_logging(cablecue::config::LogLevel level) {
  std::shared_ptr<spdlog::logger> logger;
  if (std::getenv("JOURNAL_STREAM") != nullptr || std::getenv("INVOCATION_ID") != nullptr) {
    logger = std::make_shared<spdlog::logger>(
        "cablecued", std::make_shared<cablecue::daemon::JournalSink>("cablecued"));
    logger->set_pattern("%v");
  } else {
    logger = spdlog::stderr_color_mt("cablecued");
    logger->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
  }
  logger->set_level(spdlog_level(level));
  spdlog::set_default_logger(logger);
  spdlog::flush_on(spdlog::level::info);
}

}  // namespace

int main(int argc, char** argv) {
  // Whatever umask it is started with, nothing the daemon creates (telemetry, the summary, the
  // command socket before its chmod) is accessible to others (as UMask=0027 in the unit).
  umask(0027);
  CLI::App app{"cablecued: real-time NMPC motion-cueing daemon for the cable robot"};
  std::string config_file;
  bool check_config = false;
  bool version = false;
  std::string summary_path;
  app.add_option("--config", config_file, cablecue::config::config_option_help());
  app.add_flag("--check-config", check_config, "validate the configuration and exit (0 or 1)");
  app.add_flag("--version", version, "print the version and exit");
  app.add_option("--summary", summary_path,
                 "write the final status and timing statistics (JSON) here at exit");
  CLI11_PARSE(app, argc, argv);
  if (version) {
    std::cout << "cablecued " << CABLECUE_VERSION << '\n';
    return 0;
  }

  const auto path = cablecue::config::resolve_config_path(config_file);
  auto loaded = cablecue::config::load_configuration(path);
  if (!loaded) {
    std::cerr << loaded.error_text();
    return 1;
  }
  if (check_config) {
    std::cerr << cablecue::config::format_errors(loaded.value().warnings);
    std::cout << path.string() << ": ok (" << loaded.value().files.size() << " files)\n";
    return 0;
  }
  set_up_logging(loaded.value().daemon.log_level);
  if (!loaded.value().warnings.empty())
    spdlog::warn("configuration warnings:\n{}",
                 cablecue::config::format_errors(loaded.value().warnings));

  // Block the signals in every thread; the main thread reads them from a signalfd.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  const int signal_fd = signalfd(-1, &signals, SFD_CLOEXEC | SFD_NONBLOCK);
  if (signal_fd < 0) {
    spdlog::critical("signalfd failed: {}", std::strerror(errno));
    return 1;
  }
  ::signal(SIGPIPE, SIG_IGN);

  spdlog::info("cablecued {} starting with {}", CABLECUE_VERSION, path.string());
  cablecue::daemon::Daemon daemon(std::move(loaded).value(), path, nullptr);
  std::string error;
  if (!daemon.start(error)) {
    spdlog::critical("cannot start: {}", error);
    return 1;
  }

  bool shutting_down = false;
  while (!daemon.cycle_ended()) {
    pollfd pfd{signal_fd, POLLIN, 0};
    if (poll(&pfd, 1, 50) <= 0) continue;
    signalfd_siginfo info{};
    while (read(signal_fd, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
      if (info.ssi_signo == SIGHUP) {
        sd_notify(0, "RELOADING=1");
        std::string reload_error;
        if (daemon.reload(reload_error)) {
          spdlog::info("SIGHUP: live settings applied");
        } else {
          spdlog::error("SIGHUP: reload rejected, running settings kept:\n{}", reload_error);
        }
        sd_notify(0, "READY=1");
      } else if (!shutting_down) {
        shutting_down = true;
        spdlog::info("{}: stopping the platform, then disabling the drives",
                     info.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
        sd_notify(0, "STOPPING=1");
        daemon.request_shutdown();
      }
    }
  }
  daemon.stop();
  const nlohmann::json summary = {{"status", daemon.status_json()},
                                  {"statistics", daemon.summary_json()}};
  spdlog::info("statistics: {}", summary["statistics"].dump());
  spdlog::info("tracking: {}", summary["status"]["tracking"].dump());
  if (!summary_path.empty()) std::ofstream(summary_path) << summary.dump(2) << '\n';
  const std::string final_state = summary["status"]["state"];
  bool drives_disabled = true;
  for (const auto& d : summary["status"]["drives"]) {
    const std::string power = d["power"];
    drives_disabled = drives_disabled && (power == "switch on disabled" ||
                                          power == "ready to switch on" || power == "switched on");
  }
  const bool configured = final_state != "connecting";
  const bool clean = shutting_down && (drives_disabled || !configured);
  spdlog::info("exit: state {}, drives {}", final_state,
               drives_disabled ? "disabled" : "NOT confirmed disabled");
  close(signal_fd);
  return clean ? 0 : 2;
}
