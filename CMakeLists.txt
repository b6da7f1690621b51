cmake_minimum_required(VERSION 3.25)
project(cablecue VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Off by default: a binary (and the Debian package) must run on any x86-64 PC, not only on the
# one it was built on. Turn it on for a build that stays on its build machine.
option(CABLECUE_NATIVE "Optimise for the CPU we build on (-march=native)" OFF)
set(CABLECUE_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")
option(CABLECUE_BUILD_BENCH "Build Google Benchmark programs" ON)
option(CABLECUE_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)

include(cmake/Warnings.cmake)
include(cmake/Dependencies.cmake)

add_compile_definitions(CABLECUE_VERSION="${PROJECT_VERSION}")

add_subdirectory(core)
add_subdirectory(platform)
add_subdirectory(formats)
add_subdirectory(config)
add_subdirectory(drivers)
add_subdirectory(emulation)
add_subdirectory(daemon)
add_subdirectory(tools)

enable_testing()
add_subdirectory(tests)
if(CABLECUE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# cmake --install and the Debian package (cpack -G DEB): packaging/Packaging.cmake.
include(packaging/Packaging.cmake)
