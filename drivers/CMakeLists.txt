# cablecue_drivers: CAN buses, CANopen / CiA 402 master, sensor decoding.
add_library(cablecue_drivers STATIC
  src/can_bus.cpp
  src/socketcan_bus.cpp
  src/unix_link_bus.cpp
  src/can_settings.cpp
  src/canopen.cpp
  src/cia402.cpp
  src/canopen_master.cpp
  src/canopen_start_up.cpp
  src/canopen_sdo_client.cpp
  src/electronic_data_sheet.cpp
)
target_include_directories(cablecue_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_drivers PUBLIC cablecue_platform cablecue_options)
# cablecue_winch_drives: the winch-drive boundary (SI units over the CANopen master).
add_library(cablecue_winch_drives STATIC src/winch_drives.cpp)
target_link_libraries(cablecue_winch_drives PUBLIC cablecue_drivers cablecue_model cablecue_options)
# (drivers library block)
