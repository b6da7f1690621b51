# Every dependency is a Debian 12 package (see tools/install-deps).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
if(CABLECUE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
# HMAC-SHA-256 of authenticated reference datagrams (libsodium-dev; at run time libsodium23,
# found by the package's shlibdeps).
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)

# SUNDIALS: Debian's SUNDIALSConfig.cmake drags in PETSc/MPI/OpenMP targets we do
# not use, so the four libraries CVODES needs are located directly.
find_path(SUNDIALS_INCLUDE_DIR cvodes/cvodes.h REQUIRED)
foreach(lib cvodes nvecserial sunmatrixdense sunlinsoldense)
  find_library(SUNDIALS_${lib}_LIBRARY sundials_${lib} REQUIRED)
  list(APPEND SUNDIALS_LIBRARIES ${SUNDIALS_${lib}_LIBRARY})
endforeach()
add_library(cablecue_sundials INTERFACE)
target_include_directories(cablecue_sundials SYSTEM INTERFACE ${SUNDIALS_INCLUDE_DIR})
target_link_libraries(cablecue_sundials INTERFACE ${SUNDIALS_LIBRARIES})
