cablecue_add_test(test_model unit SOURCES test_model.cpp LIBS cablecue_core)
# Eigen's allocation check is an assertion: the solver's sources again, with it enabled.
# (qp tests)
cablecue_add_test(test_plant unit SOURCES test_plant.cpp LIBS cablecue_plant)
# (plant tests)
cablecue_add_test(test_config unit SOURCES test_config.cpp LIBS cablecue_config)
# (config tests)
cablecue_add_test(test_can_codec unit SOURCES test_can_codec.cpp LIBS cablecue_drivers)
cablecue_add_test(test_can_cia402 unit SOURCES test_can_cia402.cpp LIBS cablecue_drivers)
cablecue_add_test(test_can_master unit
  SOURCES test_can_master.cpp ../support/allocation_counter.cpp LIBS cablecue_drivers)
cablecue_add_test(test_can_unix_link unit SOURCES test_can_unix_link.cpp LIBS cablecue_drivers)
# (can tests)
cablecue_add_test(test_maneuver unit SOURCES test_maneuver.cpp LIBS cablecue_maneuver cablecue_core)
# (maneuver tests)
cablecue_add_test(test_state_estimator unit
  SOURCES test_state_estimator.cpp ../support/allocation_counter.cpp
  LIBS cablecue_estimator cablecue_plant)
# (estimator tests)
# The tools are exercised end to end against the real components.
# (daemon-io tests)
# (control tests)
