# pihyst::repro: the paper's simulations and their JSON, Table II on the simulated plant
# (identification + the loop: table2.cpp needs pihyst::identify, i.e. Eigen and NLopt; no
# public header of this target includes an identify header), feedback on that plant, the
# coupled XY stage (xy.cpp: identify_tool's coupled identification) and the scan-speed study.
pihyst_add_library(repro repro.cpp repro_json.cpp table2.cpp feedback.cpp run_errors.cpp xy.cpp scan_speed.cpp)
target_link_libraries(pihyst_repro PUBLIC pihyst::runtime pihyst::io PRIVATE pihyst::offline pihyst::identify pihyst::identify_tool)
