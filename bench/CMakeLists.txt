# Google Benchmark programs (not part of ctest).
function(cablecue_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark cablecue_options)
endfunction()
cablecue_add_bench(bench_model SOURCES bench_model.cpp LIBS cablecue_model)
cablecue_add_bench(bench_qp SOURCES bench_qp.cpp LIBS cablecue_bench_support)
# (qp benchmarks)
cablecue_add_bench(bench_plant SOURCES bench_plant.cpp LIBS cablecue_plant)
# (plant benchmarks)
# (control benchmarks)
cablecue_add_bench(bench_estimator SOURCES bench_estimator.cpp LIBS cablecue_estimator_harness)
# (estimator benchmarks)
# HPIPM anchor (docs/performance.md): built only when CABLECUE_HPIPM_DIR names the prefix that
# bench/hpipm/build-anchor installed to (PREFIX/hpipm, PREFIX/blasfeo); never part of the product.
set(CABLECUE_HPIPM_DIR "" CACHE PATH "install prefix of HPIPM + BLASFEO (bench/hpipm/build-anchor)")
if(CABLECUE_HPIPM_DIR)
  find_path(CABLECUE_HPIPM_INCLUDE hpipm_d_ocp_qp_ipm.h PATHS ${CABLECUE_HPIPM_DIR}/hpipm/include
            NO_DEFAULT_PATH)
  find_path(CABLECUE_BLASFEO_INCLUDE blasfeo.h PATHS ${CABLECUE_HPIPM_DIR}/blasfeo/include
            NO_DEFAULT_PATH)
  find_library(CABLECUE_HPIPM_LIB hpipm PATHS ${CABLECUE_HPIPM_DIR}/hpipm/lib NO_DEFAULT_PATH)
  find_library(CABLECUE_BLASFEO_LIB blasfeo PATHS ${CABLECUE_HPIPM_DIR}/blasfeo/lib NO_DEFAULT_PATH)
  if(CABLECUE_HPIPM_INCLUDE AND CABLECUE_BLASFEO_INCLUDE AND CABLECUE_HPIPM_LIB AND CABLECUE_BLASFEO_LIB)
    add_executable(cablecue-hpipm-qp hpipm/hpipm_qp.cpp)
    target_include_directories(cablecue-hpipm-qp SYSTEM PRIVATE ${CABLECUE_HPIPM_INCLUDE}
                               ${CABLECUE_BLASFEO_INCLUDE})
    target_link_libraries(cablecue-hpipm-qp PRIVATE cablecue_qpdump ${CABLECUE_HPIPM_LIB}
                          ${CABLECUE_BLASFEO_LIB} m cablecue_options)
    message(STATUS "HPIPM anchor: ${CABLECUE_HPIPM_LIB}")
  else()
    message(WARNING "CABLECUE_HPIPM_DIR=${CABLECUE_HPIPM_DIR}: HPIPM/BLASFEO not found; "
                    "cablecue-hpipm-qp not built (see bench/hpipm/build-anchor)")
  endif()
endif()
# bench/hpipm/compare's parsing and arithmetic on canned rows, and qpbench --csv's format; needs
# no HPIPM.
add_test(NAME test_hpipm_compare
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/hpipm/test_compare.py ${CMAKE_BINARY_DIR})
set_tests_properties(test_hpipm_compare PROPERTIES LABELS unit TIMEOUT 120)
