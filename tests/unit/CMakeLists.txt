cablecue_add_test(test_model unit SOURCES test_model.cpp LIBS cablecue_core)
