# Loaders, the simulated plant, trajectories, the loop and its ring, histogram, ffctl
# configuration, LCM commands, and CAN (the protocol codec is header only, so it is also
# cross-built; the SocketCAN driver runs over socketpair(AF_UNIX, SOCK_SEQPACKET)).
pihyst_add_test(NAME test_can_protocol SOURCES test_can_protocol.cpp)
pihyst_add_test(NAME test_model_file SOURCES test_model_file.cpp LIBS pihyst::io)
pihyst_add_test(NAME test_model_file_rate SOURCES test_model_file_rate.cpp LIBS pihyst::io)
pihyst_add_test(NAME test_csv SOURCES test_csv.cpp LIBS pihyst::io)
pihyst_add_test(NAME test_output_file SOURCES test_output_file.cpp LIBS pihyst::io)
pihyst_add_test(NAME test_sim_plant SOURCES test_sim_plant.cpp LIBS pihyst::runtime)
pihyst_add_test(NAME test_spsc_ring SOURCES test_spsc_ring.cpp LIBS pihyst::runtime)
pihyst_add_test(NAME test_trajectory SOURCES test_trajectory.cpp LIBS pihyst::runtime)
# test_loop runs the embedded configuration (ffctl) and compares the loop with the off-line plan (tools).
pihyst_add_test(NAME test_loop SOURCES test_loop.cpp LIBS pihyst::ffctl pihyst::tools)
pihyst_add_test(NAME test_ffctl_config SOURCES test_ffctl_config.cpp LIBS pihyst::ffctl)
pihyst_add_test(NAME test_lcm_command SOURCES test_lcm_command.cpp LIBS pihyst::lcm)
pihyst_add_test(NAME test_histogram SOURCES test_histogram.cpp LIBS pihyst::runtime)
pihyst_add_test(NAME test_can_driver SOURCES test_can_driver.cpp LIBS pihyst::ffctl)
pihyst_add_test(NAME test_analog_driver SOURCES test_analog_driver.cpp LIBS pihyst::daq)
pihyst_add_test(NAME test_shipped_configs SOURCES test_shipped_configs.cpp LIBS pihyst::ffctl)
pihyst_add_test(NAME test_feedback_loop SOURCES test_feedback_loop.cpp LIBS pihyst::ffctl)
pihyst_add_test(NAME test_loop_golden SOURCES test_loop_golden.cpp LIBS pihyst::ffctl)
# The loop's per-axis stages on their own (issue 23's split): limits, feedback, the pipeline.
pihyst_add_test(NAME test_safety_limits SOURCES test_safety_limits.cpp LIBS pihyst::runtime)
pihyst_add_test(NAME test_feedback_path SOURCES test_feedback_path.cpp LIBS pihyst::runtime)
pihyst_add_test(NAME test_axis_pipeline SOURCES test_axis_pipeline.cpp LIBS pihyst::runtime)
# More than one axis in the loop (issue 23): A simulated plants behind one driver.
pihyst_add_test(NAME test_multi_axis_loop SOURCES test_multi_axis_loop.cpp LIBS pihyst::ffctl)
