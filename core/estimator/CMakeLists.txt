# cablecue_estimator: state estimation (forward kinematics, twist, EKF, health).
add_library(cablecue_estimator STATIC src/state_estimator.cpp src/estimator_kinematics.cpp
  src/estimator_ekf.cpp)
target_include_directories(cablecue_estimator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_estimator PUBLIC cablecue_model cablecue_options)
