# pihyst::tools: what the pihyst command-line tool computes: feed-forward plans, the
# paper's simulations, and Table II on the simulated plant (identification + the loop:
# table2.cpp is the one source here that needs pihyst::identify, i.e. Eigen and NLopt;
# no public header of this target includes an identify header).
# trajectory_tools.cpp is pihyst::trajectory_tools (top-level CMakeLists.txt: the core
# tests link it too).
pihyst_add_library(tools plan.cpp repro.cpp table2.cpp feedback.cpp)
target_link_libraries(pihyst_tools PUBLIC pihyst::runtime pihyst::io pihyst::trajectory_tools PRIVATE pihyst::identify)
