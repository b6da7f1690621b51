# daemon/: cablecued and its parts.
# --- cablecue_daemon: the cycle's state machine and safety supervisor, real-time plumbing ---
add_library(cablecue_daemon STATIC src/supervisor.cpp src/realtime.cpp)
target_include_directories(cablecue_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_daemon PUBLIC cablecue_core Threads::Threads cablecue_options)
# (daemon block)
