# pihyst::runtime: the real-time loop and what it runs on: the driver interface, the SPSC
# ring and the latency histogram (headers), the simulated plant, the trajectories, the
# loop's compensator, and the loop statistics' JSON.
# rt_compensator.cpp stays in src/ until the unified compensator lands (core branch).
pihyst_add_library(runtime loop.cpp sim_plant.cpp trajectory.cpp stats_json.cpp ${PROJECT_SOURCE_DIR}/src/rt_compensator.cpp)
target_link_libraries(pihyst_runtime PUBLIC pihyst::core pihyst::io Threads::Threads nlohmann_json::nlohmann_json)
