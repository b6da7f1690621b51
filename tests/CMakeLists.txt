include(GoogleTest)

# The tests read the shipped configuration, maneuvers and docs from the source tree.
add_compile_definitions(CABLECUE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# cablecue_add_test(NAME LABEL SOURCES... [LIBS ...])
function(cablecue_add_test name label)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main cablecue_options)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
endfunction()

# The cable-robot QP generator, shared by the QP tests and bench_qp.
add_library(cablecue_bench_support STATIC support/cable_robot_qp.cpp)
target_include_directories(cablecue_bench_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(cablecue_bench_support PUBLIC cablecue_qp cablecue_control cablecue_model cablecue_options)

# The drives plant in a loop (tests/support/estimator_harness), shared by the estimator's tests
# and bench_estimator.
add_library(cablecue_estimator_harness STATIC support/estimator_harness.cpp)
target_include_directories(cablecue_estimator_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(cablecue_estimator_harness
  PUBLIC cablecue_estimator cablecue_plant cablecue_model cablecue_options)

add_subdirectory(unit)
add_subdirectory(hil)
add_subdirectory(soak)
# (hil tests)
# Fuzz targets: their bodies and test_fuzz_regressions (label unit) in every build; the libFuzzer
# programs (label fuzz) with clang and -DCABLECUE_BUILD_FUZZ=ON.
include(${CMAKE_CURRENT_SOURCE_DIR}/fuzz/targets.cmake)
if(CABLECUE_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
# The layers of docs/architecture.md: the check passes on the tree and fails on planted includes.
add_test(NAME test_check_layers
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layers/test_check_layers.py ${PROJECT_SOURCE_DIR})
set_tests_properties(test_check_layers PROPERTIES LABELS unit TIMEOUT 120)
