# cablecue_emulation: the test doubles of the drives side (in-process fake CAN bus, emulated
# CiA 402 drive), for the unit tests and cablecue-sim. The daemon does not link it.
add_library(cablecue_emulation STATIC
  src/fake_can_bus.cpp
  src/drive_emulator.cpp
)
target_include_directories(cablecue_emulation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# model: the emulated drive converts WinchMeasurements to PDO units.
target_link_libraries(cablecue_emulation PUBLIC cablecue_drivers cablecue_model cablecue_options)
