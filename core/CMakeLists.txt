# core/: pure computation, no I/O, nothing of ours below it. One library per part:
# cablecue_core (model, RK4, force distribution, winch model), cablecue_qp, cablecue_plant
# (CVODES), cablecue_estimator, cablecue_control (OCP, RTI, reference prediction).
add_library(cablecue_core STATIC
  src/machine.cpp
  src/quaternion.cpp
  src/robot_model.cpp
  src/rk4.cpp
  src/controlled_stop.cpp
  src/force_distribution.cpp
  src/winch.cpp
)
target_include_directories(cablecue_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_core PUBLIC Eigen3::Eigen cablecue_options)

# --- cablecue_qp: interior-point OCP-QP solver (generic sizes, Eigen only) ---
add_library(cablecue_qp STATIC src/ocp_qp.cpp src/qp_solver.cpp src/qp_solver_fixed.cpp
  src/qp_solver_dynamic.cpp)
target_include_directories(cablecue_qp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_qp PUBLIC Eigen3::Eigen cablecue_options)
# (qp library block)

# --- cablecue_plant: CVODES plants ---
add_library(cablecue_plant STATIC src/rigid_body_plant.cpp src/drives_plant.cpp)
target_link_libraries(cablecue_plant PUBLIC cablecue_core cablecue_options PRIVATE cablecue_sundials)
# (plant library block)

# --- cablecue_estimator: state estimation (forward kinematics, twist, EKF, health) ---
add_library(cablecue_estimator STATIC src/state_estimator.cpp src/estimator_kinematics.cpp
  src/estimator_ekf.cpp)
target_link_libraries(cablecue_estimator PUBLIC cablecue_core cablecue_options)
# (estimator library block)

# --- cablecue_control: OCP, RTI controller, reference prediction ---
add_library(cablecue_control STATIC src/reference_prediction.cpp src/rti_controller.cpp
  src/washout.cpp)
target_link_libraries(cablecue_control PUBLIC cablecue_core cablecue_qp cablecue_options)
# (control library block)
