cablecue_add_test(test_model unit SOURCES test_model.cpp LIBS cablecue_model cablecue_control)
cablecue_add_test(test_qp unit SOURCES test_qp.cpp qp_test_support.cpp ../support/allocation_counter.cpp
  LIBS cablecue_qp cablecue_bench_support)
cablecue_add_test(test_qp_dump unit SOURCES test_qp_dump.cpp qp_test_support.cpp
  LIBS cablecue_qpdump cablecue_bench_support)
target_compile_definitions(test_qp_dump PRIVATE CABLECUE_QPBENCH="$<TARGET_FILE:cablecue-qpbench>")
add_dependencies(test_qp_dump cablecue-qpbench)
# Eigen's allocation check is an assertion: the solver's sources again, with it enabled.
cablecue_add_test(test_qp_no_malloc unit
  SOURCES test_qp_no_malloc.cpp qp_test_support.cpp ${CABLECUE_QP_SOURCES} LIBS Eigen3::Eigen)
target_include_directories(test_qp_no_malloc PRIVATE ${PROJECT_SOURCE_DIR}/core/qp/include
  ${PROJECT_SOURCE_DIR}/core/model/include)
target_compile_definitions(test_qp_no_malloc PRIVATE EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(test_qp_no_malloc PRIVATE -UNDEBUG)
# (qp tests)
cablecue_add_test(test_plant unit SOURCES test_plant.cpp LIBS cablecue_plant)
cablecue_add_test(test_braked_plant unit SOURCES test_braked_plant.cpp LIBS cablecue_sim)
# (plant tests)
cablecue_add_test(test_config unit SOURCES test_config.cpp LIBS cablecue_config)
cablecue_add_test(test_config_sections unit SOURCES test_config_sections.cpp LIBS cablecue_config)
cablecue_add_test(test_config_docs unit SOURCES test_config_docs.cpp LIBS cablecue_config)
# (config tests)
cablecue_add_test(test_can_codec unit SOURCES test_can_codec.cpp LIBS cablecue_drivers)
cablecue_add_test(test_can_cia402 unit SOURCES test_can_cia402.cpp LIBS cablecue_drivers)
cablecue_add_test(test_can_master unit
  SOURCES test_can_master.cpp ../support/allocation_counter.cpp LIBS cablecue_emulation)
cablecue_add_test(test_drive_emulator unit SOURCES test_drive_emulator.cpp
  LIBS cablecue_emulation cablecue_plant)
cablecue_add_test(test_drive_od unit SOURCES test_drive_od.cpp LIBS cablecue_emulation)
cablecue_add_test(test_electronic_data_sheet unit SOURCES test_electronic_data_sheet.cpp
  LIBS cablecue_config cablecue_emulation)
cablecue_add_test(test_can_unix_link unit SOURCES test_can_unix_link.cpp LIBS cablecue_drivers)
cablecue_add_test(test_winch_drives unit SOURCES test_winch_drives.cpp
  LIBS cablecue_winch_drives cablecue_emulation)
# (can tests)
cablecue_add_test(test_rti_controller unit
  SOURCES test_rti_controller.cpp ../support/allocation_counter.cpp
  LIBS cablecue_control cablecue_plant)
cablecue_add_test(test_maneuver unit SOURCES test_maneuver.cpp LIBS cablecue_maneuver cablecue_model)
# (maneuver tests)
cablecue_add_test(test_state_estimator unit
  SOURCES test_state_estimator.cpp test_state_estimator_kinematics.cpp
    test_state_estimator_timing.cpp ../support/allocation_counter.cpp
  LIBS cablecue_estimator_harness)
# (estimator tests)
cablecue_add_test(test_reference_datagram unit SOURCES test_reference_datagram.cpp
  LIBS cablecue_daemon_io)
cablecue_add_test(test_reference_datagram_auth unit
  SOURCES test_reference_datagram_auth.cpp ../support/allocation_counter.cpp LIBS cablecue_daemon_io)
cablecue_add_test(test_reference_input unit
  SOURCES test_reference_input.cpp ../support/allocation_counter.cpp LIBS cablecue_daemon_io)
cablecue_add_test(test_telemetry unit
  SOURCES test_telemetry.cpp ../support/allocation_counter.cpp LIBS cablecue_daemon_io)
cablecue_add_test(test_command_protocol unit SOURCES test_command_protocol.cpp
  LIBS cablecue_daemon_io)
cablecue_add_test(test_command_server unit SOURCES test_command_server.cpp LIBS cablecue_daemon_io)
# The tools are exercised end to end against the real components.
target_compile_definitions(test_reference_input PRIVATE
  CABLECUE_SEND_EXE="$<TARGET_FILE:cablecue-send>")
add_dependencies(test_reference_input cablecue-send)
target_compile_definitions(test_command_server PRIVATE CABLECUECTL_EXE="$<TARGET_FILE:cablecuectl>")
add_dependencies(test_command_server cablecuectl)
# (daemon-io tests)
cablecue_add_test(test_reference_csv unit SOURCES test_reference_csv.cpp LIBS cablecue_formats)
cablecue_add_test(test_replay unit SOURCES test_replay.cpp LIBS cablecue_replay cablecue_daemon_io)
cablecue_add_test(test_supervisor unit SOURCES test_supervisor.cpp LIBS cablecue_daemon)
cablecue_add_test(test_fault_docs unit SOURCES test_fault_docs.cpp LIBS cablecue_daemon)
cablecue_add_test(test_journal unit SOURCES test_journal.cpp LIBS cablecue_daemon_app)
cablecue_add_test(test_status_view unit SOURCES test_status_view.cpp ../../tools/status_view.cpp
  LIBS nlohmann_json::nlohmann_json)
cablecue_add_test(test_realtime unit SOURCES test_realtime.cpp LIBS cablecue_daemon)
cablecue_add_test(test_cycle_watchdog unit SOURCES test_cycle_watchdog.cpp LIBS cablecue_daemon)
cablecue_add_test(test_allocation_counter unit
  SOURCES test_allocation_counter.cpp ../support/allocation_counter.cpp LIBS Eigen3::Eigen)
cablecue_add_test(test_control_cycle unit
  SOURCES test_control_cycle.cpp ../support/cycle_bench.cpp ../support/allocation_counter.cpp
  LIBS cablecue_daemon_app cablecue_sim cablecue_config)
cablecue_add_test(test_live_reload unit SOURCES test_live_reload.cpp
  LIBS cablecue_daemon_app cablecue_config)
cablecue_add_test(test_calibration unit
  SOURCES test_calibration.cpp ../support/cycle_bench.cpp ../support/allocation_counter.cpp
  LIBS cablecue_daemon_app cablecue_sim cablecue_config)
add_test(NAME test_cablecued_cli
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_cablecued_cli.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(test_cablecued_cli PROPERTIES LABELS unit TIMEOUT 120)
add_test(NAME test_cablecuectl_completion
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_cablecuectl_completion.sh ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:cablecuectl>)
set_tests_properties(test_cablecuectl_completion PROPERTIES LABELS unit TIMEOUT 60)
add_test(NAME test_install_layout
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_install_layout.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(test_install_layout PROPERTIES LABELS unit TIMEOUT 120)
# (control tests)
cablecue_add_test(test_washout unit SOURCES test_washout.cpp ../support/allocation_counter.cpp
  LIBS cablecue_replay cablecue_plant cablecue_maneuver)
cablecue_add_test(test_controlled_stop unit
  SOURCES test_controlled_stop.cpp ../support/allocation_counter.cpp LIBS cablecue_control)
cablecue_add_test(test_perceived_objective unit
  SOURCES test_perceived_objective.cpp ../support/allocation_counter.cpp
  LIBS cablecue_control cablecue_plant)
cablecue_add_test(test_vestibular_model unit
  SOURCES test_vestibular_model.cpp ../support/allocation_counter.cpp LIBS cablecue_control)
cablecue_add_test(test_prediction unit SOURCES test_prediction.cpp ../support/allocation_counter.cpp
  LIBS cablecue_replay)
add_test(NAME test_sweep COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_sweep.sh ${CMAKE_BINARY_DIR})
set_tests_properties(test_sweep PROPERTIES LABELS unit TIMEOUT 120)
# (evaluation tests block)
# The interface checks of tests/cablecue_test/contract.py reject broken files; nothing in the
# repository points outside it.
add_test(NAME test_contract
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_contract.py -v)
set_tests_properties(test_contract PROPERTIES LABELS unit TIMEOUT 60
                     ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/tests:${PROJECT_SOURCE_DIR}/tools")
add_test(NAME test_self_contained
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_self_contained.py ${PROJECT_SOURCE_DIR})
set_tests_properties(test_self_contained PROPERTIES LABELS unit TIMEOUT 60)
# docs/interfaces.md's code tables against the enums and their names in the sources.
add_test(NAME test_interfaces_doc
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_interfaces_doc.py ${PROJECT_SOURCE_DIR})
set_tests_properties(test_interfaces_doc PROPERTIES LABELS unit TIMEOUT 60)
