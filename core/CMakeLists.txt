# cablecue_core: pure computation (model, integrators, OCP, QP, RTI, estimator, plants).
# Depends on nothing of ours; no I/O.
add_library(cablecue_core STATIC
  src/machine.cpp
  src/quaternion.cpp
  src/robot_model.cpp
  src/rk4.cpp
  src/force_distribution.cpp
)
target_include_directories(cablecue_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_core PUBLIC Eigen3::Eigen cablecue_options PRIVATE cablecue_sundials)

# --- cablecue_qp: interior-point OCP-QP solver (generic sizes, Eigen only) ---
# (qp library block)

# --- cablecue_plant: CVODES plants and the winch model ---
# (plant library block)

# --- cablecue_control: OCP, RTI controller, reference prediction ---
# (control library block)
