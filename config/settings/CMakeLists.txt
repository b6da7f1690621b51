# cablecue_settings: the plain settings structs the configuration loader fills for the daemon
# (realtime, supervisor, safety, reference, telemetry, command socket) and their validate()
# functions. It is the config layer's part that the daemon's libraries link: it depends on
# nothing of the daemon and not on yaml-cpp or the loader (cablecue_config), so the daemon's
# components take their settings from here while config includes no daemon header. Not
# header-only: the validate() functions and the reference-file check have implementations that
# the loader and the daemon's components share.
add_library(cablecue_settings STATIC
  src/reference_settings.cpp
  src/telemetry_settings.cpp
  src/command_settings.cpp
)
target_include_directories(cablecue_settings PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_settings PUBLIC cablecue_model cablecue_control cablecue_formats
                      cablecue_options)
