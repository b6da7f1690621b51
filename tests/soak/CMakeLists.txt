# Soak (issue 8, label soak): the controller through cablecue-replay over back-to-back maneuvers,
# faster than real time; and the daemon against the emulated drives in real time on the unix
# link, with faults injected and recovered from ride after ride. CI runs a short version of
# each; the long runs (60 min of maneuvers, 15 min real time) are the same scripts with
# --minutes (docs/safety.md, "Soak").
add_test(NAME soak_replay
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak_replay.py
                 --bindir ${CMAKE_BINARY_DIR}/bin --config ${PROJECT_SOURCE_DIR}/config/cablecue.yaml
                 --maneuvers ${PROJECT_SOURCE_DIR}/data/maneuvers --minutes 10
                 --out ${CMAKE_CURRENT_BINARY_DIR}/replay)
set_tests_properties(soak_replay PROPERTIES LABELS "soak" TIMEOUT 600
                     ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/tests")
# Real time: with the HIL tests, one at a time (label hil); like the fault-injection suite
# (label fault) not repeated under ASan, whose slowdown the real-time physics cannot absorb.
add_test(NAME hil_soak
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak_hil.py
                 --bindir ${CMAKE_BINARY_DIR}/bin --config-dir ${PROJECT_SOURCE_DIR}/config
                 --maneuver ${PROJECT_SOURCE_DIR}/data/maneuvers/car_double-lane-change.csv
                 --port 47813 --minutes 1.2 --out ${CMAKE_CURRENT_BINARY_DIR}/hil)
# PYTHONPATH: the test support package, the session, and fault_injection.py's scenarios.
set_tests_properties(hil_soak PROPERTIES LABELS "hil;soak;fault" TIMEOUT 900 ENVIRONMENT
  "PYTHONPATH=${PROJECT_SOURCE_DIR}/tests:${PROJECT_SOURCE_DIR}/tools:${PROJECT_SOURCE_DIR}/tests/hil")
