# libFuzzer programs (clang, ASan+UBSan), one per body of fuzz_targets.hpp, and their CTest runs
# (label fuzz): each fuzzes a copy of its seed corpus for CABLECUE_FUZZ_SECONDS and fails on any
# finding. Added with -DCABLECUE_BUILD_FUZZ=ON; `cmake --build B --target cablecue_fuzz`.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "CABLECUE_BUILD_FUZZ needs clang: CC=clang CXX=clang++ cmake ...")
endif()

# Coverage instrumentation and the sanitizers for everything the targets reach (the libraries
# link cablecue_options too, so they are instrumented as well).
target_compile_options(cablecue_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
  -fno-omit-frame-pointer -fno-sanitize-recover=all)
target_link_options(cablecue_options INTERFACE -fsanitize=address,undefined)
target_compile_definitions(cablecue_options INTERFACE CABLECUE_SANITIZED=1)

set(CABLECUE_FUZZ_SECONDS 20 CACHE STRING "Fuzzing time of each CTest fuzz run, s")
# Per target: the longest input (a reference datagram has up to 48 032 bytes; the command socket
# refuses lines over 8 192 bytes) and a dictionary where one helps.
set(fuzz_can_frames_options -max_len=4096)
set(fuzz_reference_datagram_options -max_len=100000)
set(fuzz_config_loader_options -max_len=16384 -dict=${CMAKE_CURRENT_SOURCE_DIR}/fuzz_config_loader.dict)
set(fuzz_command_request_options -max_len=8192 -dict=${CMAKE_CURRENT_SOURCE_DIR}/fuzz_command_request.dict)

set(fuzz_programs)
foreach(name fuzz_can_frames fuzz_reference_datagram fuzz_config_loader fuzz_command_request)
  add_executable(${name} fuzz_main.cpp)
  target_compile_definitions(${name} PRIVATE CABLECUE_FUZZ_BODY=${name})
  target_link_libraries(${name} PRIVATE cablecue_fuzz_targets cablecue_options)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_test(NAME ${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-fuzz-test $<TARGET_FILE:${name}>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                   ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}
                   ${CMAKE_CURRENT_BINARY_DIR}/${name} ${CABLECUE_FUZZ_SECONDS} ${${name}_options})
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 300)
  list(APPEND fuzz_programs ${name})
endforeach()
add_custom_target(cablecue_fuzz DEPENDS ${fuzz_programs})
