# The fuzz targets' bodies (tests/fuzz/fuzz_targets.hpp): one library for the libFuzzer programs
# (tests/fuzz/CMakeLists.txt, with -DCABLECUE_BUILD_FUZZ=ON) and for test_fuzz_regressions, which
# replays every seed-corpus and crash-regression file through them in every build (label unit).
set(cablecue_fuzz_dir ${CMAKE_CURRENT_LIST_DIR})
add_library(cablecue_fuzz_targets STATIC
  ${cablecue_fuzz_dir}/fuzz_can_frames.cpp
  ${cablecue_fuzz_dir}/fuzz_reference_datagram.cpp
  ${cablecue_fuzz_dir}/fuzz_config_loader.cpp
  ${cablecue_fuzz_dir}/fuzz_command_request.cpp
  ${cablecue_fuzz_dir}/../support/allocation_counter.cpp)
target_include_directories(cablecue_fuzz_targets PUBLIC ${cablecue_fuzz_dir}
  PRIVATE ${PROJECT_SOURCE_DIR}/drivers/src)  # linux_can_frame.hpp
target_link_libraries(cablecue_fuzz_targets PUBLIC cablecue_drivers cablecue_emulation cablecue_daemon_io
  cablecue_config cablecue_options)

cablecue_add_test(test_fuzz_regressions unit SOURCES ${cablecue_fuzz_dir}/../unit/test_fuzz_regressions.cpp
  LIBS cablecue_fuzz_targets)
