# pihyst::tools: what the pihyst command-line tool computes: feed-forward plans, running
# a model forward, a model's conditioning, the paper's simulations and their JSON, and
# Table II on the simulated plant (identification + the loop: table2.cpp is the one
# source here that needs pihyst::identify, i.e. Eigen and NLopt; no public header of
# this target includes an identify header).
# trajectory_tools.cpp is pihyst::trajectory_tools (top-level CMakeLists.txt: the core
# tests link it too).
pihyst_add_library(tools plan.cpp simulate.cpp model_info.cpp repro.cpp repro_json.cpp table2.cpp feedback.cpp)
target_link_libraries(pihyst_tools PUBLIC pihyst::runtime pihyst::io pihyst::trajectory_tools PRIVATE pihyst::identify)

# pihyst::identify_tool: `pihyst identify` from records already read (its options, the
# records' checks, the fit, the model file and the report), for the tool and the Python
# module. Its header includes the identify headers, hence a target of its own.
pihyst_add_library(identify_tool identify_model.cpp)
target_link_libraries(pihyst_identify_tool PUBLIC pihyst::io pihyst::identify)
