# cablecue_platform: header-only wrappers of the operating system that several layers share
# (clocks). Not for core/, which is pure computation; drivers, daemon and tools may link it.
add_library(cablecue_platform INTERFACE)
target_include_directories(cablecue_platform INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
