# cablecue_qp: the interior-point OCP-QP solver (Riccati recursion, generic and compile-time
# sizes). It uses only the model's size constants (cablecue/model/types.hpp, header only).
set(CABLECUE_QP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/ocp_qp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/qp_solver.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/qp_solver_fixed.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/qp_solver_fixed_perceived.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/qp_solver_dynamic.cpp CACHE INTERNAL "the QP solver's sources")
add_library(cablecue_qp STATIC ${CABLECUE_QP_SOURCES})
target_include_directories(cablecue_qp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${PROJECT_SOURCE_DIR}/core/model/include)
target_link_libraries(cablecue_qp PUBLIC Eigen3::Eigen cablecue_options)
