# cablecue_config: YAML configuration loader and validation (yaml-cpp).
add_subdirectory(settings)
add_library(cablecue_config STATIC
  src/diagnostics.cpp
  src/yaml_reader.cpp
  src/document.cpp
  src/validation.cpp
  src/machine_section.cpp
  src/controller_section.cpp
  src/plant_section.cpp
  src/estimator_section.cpp
  src/can_section.cpp
  src/daemon_section.cpp
  src/command_section.cpp
  src/configuration.cpp
  src/live_settings.cpp
  src/config_path.cpp
)
# cablecue_settings (settings/): the structs of DaemonSettings and their validate() functions; the
# loader fills them and includes nothing of the daemon.
target_include_directories(cablecue_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_config PUBLIC cablecue_model cablecue_control cablecue_plant cablecue_estimator cablecue_drivers
                      cablecue_settings yaml-cpp cablecue_options)
# Only the configuration's path lookup needs the source tree (config_path.hpp); nothing else of
# the product is compiled with it, so a binary does not depend on where it was built.
set_source_files_properties(src/config_path.cpp PROPERTIES
  COMPILE_DEFINITIONS CABLECUE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# (config library block)
