# cablecue_config: YAML configuration loader and validation (yaml-cpp).
add_library(cablecue_config STATIC
  src/diagnostics.cpp
  src/yaml_reader.cpp
  src/document.cpp
  src/validation.cpp
  src/machine_section.cpp
  src/controller_section.cpp
  src/plant_section.cpp
  src/configuration.cpp
  src/live_settings.cpp
  src/config_path.cpp
)
target_include_directories(cablecue_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_config PUBLIC cablecue_core yaml-cpp cablecue_options)
# (config library block)
