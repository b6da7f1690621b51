# cablecue_formats: the project's data files, read and written in one place (the reference CSV
# of docs/interfaces.md). Above core (it uses core's types), below daemon and tools, which both read
# reference files: the daemon's playback must not depend on tools/.
add_library(cablecue_formats STATIC src/reference_csv.cpp)
target_include_directories(cablecue_formats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_formats PUBLIC cablecue_model cablecue_control cablecue_options)
