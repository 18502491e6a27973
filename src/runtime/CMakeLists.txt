# pihyst::runtime: the real-time loop and what it runs on: the driver interface, the SPSC
# ring and the latency histogram (headers), the simulated plant, the trajectories, the
# loop's compensator, and the loop statistics' JSON.
pihyst_add_library(runtime loop.cpp axis_pipeline.cpp feedback_path.cpp sim_plant.cpp coupled_sim_plant.cpp plant_from_model.cpp
  plant_run.cpp trajectory.cpp rt_compensator.cpp stats_json.cpp control_config.cpp)
target_link_libraries(pihyst_runtime PUBLIC pihyst::core pihyst::driver pihyst::io Threads::Threads nlohmann_json::nlohmann_json PRIVATE pihyst::offline)
