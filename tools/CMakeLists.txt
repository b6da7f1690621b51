# (daemon tools block)
# (qp tools block)
add_library(cablecue_maneuver STATIC
  maneuver/signal_tools.cpp maneuver/vehicle_motion.cpp maneuver/reference_csv.cpp
  maneuver/car_track.cpp maneuver/car_scenarios.cpp maneuver/helicopter_track.cpp
  maneuver/helicopter_scenarios.cpp maneuver/maneuver.cpp maneuver/maneuver_cli.cpp)
target_include_directories(cablecue_maneuver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cablecue_maneuver PUBLIC Eigen3::Eigen cablecue_options PRIVATE CLI11::CLI11)
add_executable(cablecue-maneuver maneuver/main.cpp)
target_link_libraries(cablecue-maneuver PRIVATE cablecue_maneuver cablecue_options)
# (maneuver tools block)
# (can tools block)

# (replay tools block)
