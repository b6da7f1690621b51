# Command-line tools: cablecue-replay, cablecue-sim, cablecue-qpbench, cablecue-maneuver, ...
add_executable(cablecuectl cablecuectl.cpp status_view.cpp)
target_link_libraries(cablecuectl PRIVATE cablecue_daemon_io CLI11::CLI11 cablecue_options)
add_executable(cablecue-send send/cablecue_send.cpp)
target_link_libraries(cablecue-send PRIVATE cablecue_daemon_io cablecue_formats CLI11::CLI11
                      cablecue_options)
# (daemon tools block)
add_library(cablecue_qpdump STATIC qp_dump.cpp)
target_include_directories(cablecue_qpdump PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cablecue_qpdump PUBLIC cablecue_qp nlohmann_json::nlohmann_json
                      cablecue_options)
add_executable(cablecue-qpbench qpbench.cpp)
target_link_libraries(cablecue-qpbench PRIVATE cablecue_qpdump cablecue_platform CLI11::CLI11
                      cablecue_options)
# (qp tools block)
add_library(cablecue_maneuver STATIC
  maneuver/signal_tools.cpp maneuver/vehicle_motion.cpp
  maneuver/car_track.cpp maneuver/car_scenarios.cpp maneuver/helicopter_track.cpp
  maneuver/helicopter_scenarios.cpp maneuver/maneuver.cpp maneuver/maneuver_cli.cpp)
target_include_directories(cablecue_maneuver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cablecue_maneuver PUBLIC cablecue_formats Eigen3::Eigen cablecue_options
                      PRIVATE CLI11::CLI11)
add_executable(cablecue-maneuver maneuver/main.cpp)
target_link_libraries(cablecue-maneuver PRIVATE cablecue_maneuver cablecue_options)
# (maneuver tools block)
# The emulated drives as a library too: the control-cycle test runs them in a thread of its own.
add_library(cablecue_sim STATIC sim/drive_simulator.cpp sim/impaired_bus.cpp)
target_include_directories(cablecue_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/sim)
target_link_libraries(cablecue_sim PUBLIC cablecue_emulation cablecue_plant cablecue_options)
add_executable(cablecue-sim sim/main.cpp)
target_link_libraries(cablecue-sim PRIVATE cablecue_sim cablecue_config CLI11::CLI11 cablecue_options)
# (can tools block)
add_library(cablecue_replay STATIC replay/replay.cpp)
target_include_directories(cablecue_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/replay)
target_link_libraries(cablecue_replay PUBLIC cablecue_formats cablecue_control cablecue_config cablecue_plant
                      cablecue_qpdump cablecue_platform nlohmann_json::nlohmann_json)
add_executable(cablecue-replay replay/main.cpp)
target_link_libraries(cablecue-replay PRIVATE cablecue_replay CLI11::CLI11 cablecue_options)
# (replay tools block)
