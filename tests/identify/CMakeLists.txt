# Identification from measured data (pihyst::identify) and the paper's Table II on the
# simulated plant.
pihyst_add_test(NAME test_identify SOURCES test_identify.cpp LIBS pihyst::identify)
pihyst_add_test(NAME test_table2 SOURCES test_table2.cpp LIBS pihyst::repro)
pihyst_add_test(NAME test_table2_layouts SOURCES test_table2_layouts.cpp LIBS pihyst::repro)
pihyst_add_test(NAME test_identify_creep SOURCES test_identify_creep.cpp LIBS pihyst::identify)
pihyst_add_test(NAME test_dynamics SOURCES test_dynamics.cpp LIBS pihyst::identify)
pihyst_add_test(NAME test_scan_speed SOURCES test_scan_speed.cpp LIBS pihyst::repro)
