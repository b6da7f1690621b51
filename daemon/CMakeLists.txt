# daemon/: cablecued and its parts.
# --- cablecue_daemon_io: the daemon's non-real-time I/O (reference input, telemetry, command socket) ---
add_library(cablecue_daemon_io STATIC
  src/reference_datagram.cpp
  src/reference_input.cpp
  src/reference_senders.cpp
  src/telemetry.cpp
  src/command_protocol.cpp
  src/command_server.cpp
  src/calibration_store.cpp
)
target_include_directories(cablecue_daemon_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_daemon_io PUBLIC cablecue_model cablecue_platform cablecue_formats
  cablecue_settings
  nlohmann_json::nlohmann_json spdlog::spdlog Threads::Threads cablecue_options
  PRIVATE PkgConfig::SODIUM)
# --- cablecue_daemon: the cycle's state machine and safety supervisor, real-time plumbing ---
add_library(cablecue_daemon STATIC src/supervisor.cpp src/realtime.cpp src/control_cycle.cpp
  src/cycle_requests.cpp src/cycle_modes.cpp src/cycle_status.cpp src/cycle_record.cpp
  src/cycle_calibration.cpp
  src/fault_monitor.cpp src/cable_controller.cpp src/cycle_watchdog.cpp)
target_include_directories(cablecue_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_daemon PUBLIC cablecue_model cablecue_control cablecue_estimator
  cablecue_platform cablecue_drivers cablecue_winch_drives cablecue_daemon_io cablecue_settings
  Threads::Threads
  cablecue_options)
# --- cablecued: the daemon (Daemon object, threads, signals, systemd) ---
add_library(cablecue_daemon_app STATIC src/daemon.cpp src/daemon_status.cpp
  src/daemon_drive_access.cpp src/cycle_stack.cpp
  src/journal.cpp src/live_reload.cpp)
target_link_libraries(cablecue_daemon_app PUBLIC cablecue_daemon cablecue_config spdlog::spdlog
  PkgConfig::SYSTEMD cablecue_options)
add_executable(cablecued src/main.cpp)
target_link_libraries(cablecued PRIVATE cablecue_daemon_app CLI11::CLI11 cablecue_options)
# (daemon block)
