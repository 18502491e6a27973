# pihyst::repro: the paper's simulations and their JSON, Table II on the simulated plant
# (identification + the loop: table2.cpp needs pihyst::identify, i.e. Eigen and NLopt; no
# public header of this target includes an identify header) and feedback on that plant.
pihyst_add_library(repro repro.cpp repro_json.cpp table2.cpp feedback.cpp scan_speed.cpp)
target_link_libraries(pihyst_repro PUBLIC pihyst::runtime pihyst::io PRIVATE pihyst::offline pihyst::identify)
