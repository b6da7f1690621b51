# cablecue_control: the RTI controller, reference prediction, the washout baseline, the
# controlled stop and the vestibular models (the perceived output).
add_library(cablecue_control STATIC src/reference_prediction.cpp src/rti_controller.cpp
  src/washout.cpp src/controlled_stop.cpp src/vestibular_model.cpp)
target_include_directories(cablecue_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_control PUBLIC cablecue_model cablecue_qp cablecue_options)
