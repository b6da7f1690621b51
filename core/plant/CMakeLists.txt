# cablecue_plant: the CVODES verification plants (rigid body; winches, elastic cables, sensors).
add_library(cablecue_plant STATIC src/rigid_body_plant.cpp src/drives_plant.cpp)
target_include_directories(cablecue_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cablecue_plant PUBLIC cablecue_model cablecue_options PRIVATE cablecue_sundials)
