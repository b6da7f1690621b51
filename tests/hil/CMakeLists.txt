# HIL tests (label hil): cablecue-sim and a test master on a real vcan — natively, or inside
# User-Mode Linux where the kernel has no CAN (tests/hil/run-on-vcan) — checked from candump.
add_executable(hil_master hil_master.cpp)
target_link_libraries(hil_master PRIVATE cablecue_drivers cablecue_model CLI11::CLI11 cablecue_options)
set_target_properties(hil_master PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

foreach(scenario run loss heartbeat-loss emcy bus-off kill)
  add_test(NAME hil_${scenario}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hil-test ${scenario} $<TARGET_FILE:cablecue-sim>
                   $<TARGET_FILE:hil_master> ${CMAKE_CURRENT_BINARY_DIR}/${scenario})
  # One vcan0 per machine when native; UML runs share the 2 cores badly: one at a time.
  # Label vcan: they need a vcan (under User-Mode Linux here, where ASan cannot run).
  set_tests_properties(hil_${scenario} PROPERTIES LABELS "hil;vcan" RESOURCE_LOCK vcan
                       TIMEOUT 300)
endforeach()

# The same emulator and master over the unix link (no kernel CAN needed), on the host.
add_test(NAME hil_unix_link
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/unix-link-test $<TARGET_FILE:cablecue-sim>
                 $<TARGET_FILE:hil_master> ${CMAKE_CURRENT_BINARY_DIR}/unix-link)
set_tests_properties(hil_unix_link PROPERTIES LABELS hil TIMEOUT 120)

# cablecued end to end (issue 6): life cycle, reload, bad datagrams, SIGTERM, tracking against
# cablecue-replay. On the unix link on the host, and on a real vcan (UML where the kernel has none).
add_test(NAME hil_daemon_unix_link
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/daemon-test unix ${CMAKE_BINARY_DIR}/bin
                 ${CMAKE_CURRENT_BINARY_DIR}/daemon-unix)
set_tests_properties(hil_daemon_unix_link PROPERTIES LABELS hil TIMEOUT 300)
add_test(NAME hil_daemon_vcan
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/daemon-test vcan ${CMAKE_BINARY_DIR}/bin
                 ${CMAKE_CURRENT_BINARY_DIR}/daemon-vcan)
set_tests_properties(hil_daemon_vcan PROPERTIES LABELS "hil;vcan" RESOURCE_LOCK vcan TIMEOUT 600
                     ENVIRONMENT CABLECUE_UML_TIMEOUT=500)

# The drives' start-up against factory drives with a wrong identity, then an SDO abort, then
# mended (docs/commissioning.md), on the unix link on the host.
add_test(NAME hil_commissioning_unix_link
         COMMAND env PYTHONPATH=${CMAKE_SOURCE_DIR}/tests:${CMAKE_SOURCE_DIR}/tools
                 /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/commissioning.py
                 --bindir ${CMAKE_BINARY_DIR}/bin --out ${CMAKE_CURRENT_BINARY_DIR}/commissioning
                 --config-dir ${CMAKE_SOURCE_DIR}/config
                 --maneuver ${CMAKE_SOURCE_DIR}/data/maneuvers/car_double-lane-change.csv
                 --port 47814)
set_tests_properties(hil_commissioning_unix_link PROPERTIES LABELS hil TIMEOUT 180)

# The reference input against other local processes (issue 19, docs/security.md): the same ride
# undisturbed, then with a second sender and a 10 000/s garbage flood, on the unix link.
add_test(NAME hil_reference_session_unix_link
         COMMAND env PYTHONPATH=${CMAKE_SOURCE_DIR}/tests:${CMAKE_SOURCE_DIR}/tools
                 /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/reference_session.py
                 --bindir ${CMAKE_BINARY_DIR}/bin --out ${CMAKE_CURRENT_BINARY_DIR}/reference-session
                 --config-dir ${CMAKE_SOURCE_DIR}/config
                 --maneuver ${CMAKE_SOURCE_DIR}/data/maneuvers/car_double-lane-change.csv
                 --port 47816)
set_tests_properties(hil_reference_session_unix_link PROPERTIES LABELS hil TIMEOUT 300)

# Fault injection (issue 8): each fault injected into cablecued mid-maneuver against
# cablecue-sim; the named fault, the reaction, the end state, the recovery and the plant's own
# record of forces, workspace and rest are checked (tests/hil/fault_injection.py).
# Every scenario runs on the host, where the real-time physics is what a machine does
# (docs/safety.md: time real-time behaviour on the host): on a native vcan when the kernel has one,
# else on the unix link (the same CANopen frames through a Unix socket).
foreach(fault heartbeat-loss drive-unplugged pdo-missing emcy encoder-jump force-stuck
        force-beyond-limit force-out-of-range reference-stops reference-bad qp-failure overrun
        sigterm sigkill loss-5 loss-20 drive-local-stop tpdo2-lost drive-reboot setpoint-nan
        iteration-cap operator-quick-stop)
  add_test(NAME hil_fault_${fault}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fault-test host ${fault} ${CMAKE_BINARY_DIR}/bin
                   ${CMAKE_CURRENT_BINARY_DIR}/fault-${fault})
  # RESOURCE_LOCK: a native run takes vcan0.
  set_tests_properties(hil_fault_${fault} PROPERTIES LABELS "hil;fault" RESOURCE_LOCK vcan
                       TIMEOUT 400)
endforeach()
# On a vcan: the interface going down (bus-off, only a kernel CAN interface has it) and a drive
# falling silent on SocketCAN. On a native vcan mid-maneuver, everything asserted. Under UML (no
# vcan in the kernel: one slow CPU for plant, drives and daemon, stalls of 100 ms) a ride's
# physics is UML's, not the machine's (docs/safety.md): there the fault strikes while the platform
# is held still, and the daemon's function is asserted — the fault named, the quick stop, the
# recovery, the platform at rest with every cable taut.
execute_process(COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-on-vcan --native-available
                RESULT_VARIABLE cablecue_no_native_vcan OUTPUT_QUIET ERROR_QUIET)
if(cablecue_no_native_vcan EQUAL 0)
  set(cablecue_vcan_faults bus-off drive-unplugged)
  set(cablecue_uml_faults)
else()
  set(cablecue_vcan_faults)
  set(cablecue_uml_faults bus-off drive-unplugged)
endif()
foreach(fault ${cablecue_uml_faults})
  add_test(NAME hil_fault_uml_${fault}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fault-test vcan ${fault} ${CMAKE_BINARY_DIR}/bin
                   ${CMAKE_CURRENT_BINARY_DIR}/fault-uml-${fault} --while-holding)
  set_tests_properties(hil_fault_uml_${fault} PROPERTIES LABELS "hil;vcan;fault"
                       RESOURCE_LOCK vcan TIMEOUT 400 ENVIRONMENT CABLECUE_UML_TIMEOUT=300)
endforeach()
foreach(fault ${cablecue_vcan_faults})
  add_test(NAME hil_fault_vcan_${fault}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fault-test vcan ${fault} ${CMAKE_BINARY_DIR}/bin
                   ${CMAKE_CURRENT_BINARY_DIR}/fault-vcan-${fault})
  set_tests_properties(hil_fault_vcan_${fault} PROPERTIES LABELS "hil;vcan;fault"
                       RESOURCE_LOCK vcan TIMEOUT 400 ENVIRONMENT CABLECUE_UML_TIMEOUT=300)
endforeach()
