# Compiler options shared by every target of the project.
add_library(cablecue_options INTERFACE)
target_compile_options(cablecue_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
# GCC 12 reports false -W(maybe-)uninitialized inside its own AVX-512 intrinsics headers when
# Eigen vectorises fixed-size products (GCC PR 105593).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(cablecue_options INTERFACE -Wno-maybe-uninitialized -Wno-uninitialized)
endif()
if(CABLECUE_NATIVE)
  target_compile_options(cablecue_options INTERFACE -march=native)
endif()
# Eigen: no aligned-heap surprises, no asserts costs in Release beyond NDEBUG.
target_compile_definitions(cablecue_options INTERFACE EIGEN_MPL2_ONLY)

if(CABLECUE_SANITIZE)
  target_compile_options(cablecue_options INTERFACE
    -fsanitize=${CABLECUE_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(cablecue_options INTERFACE -fsanitize=${CABLECUE_SANITIZE})
  # The sanitizers' shadow memory (terabytes reserved) must not be mlockall'ed.
  target_compile_definitions(cablecue_options INTERFACE CABLECUE_SANITIZED=1)
endif()
