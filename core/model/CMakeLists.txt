# cablecue_model: the cable robot (paper eq. 2, 5–6) with analytic derivatives, RK4 with exact
# sensitivities, the static force distribution and the winch model; the state, input and output
# types every other library uses.
add_library(cablecue_model STATIC src/machine.cpp src/quaternion.cpp src/robot_model.cpp
  src/rk4.cpp src/force_distribution.cpp src/winch.cpp)
target_include_directories(cablecue_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_model PUBLIC Eigen3::Eigen cablecue_options)
