# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests/runtime
# Build directory: /work/wt-robust/build2/tests/runtime
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
include("/work/wt-robust/build2/tests/runtime/test_can_protocol[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_model_file[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_model_file_rate[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_csv[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_sim_plant[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_spsc_ring[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_trajectory[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_loop[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_ffctl_config[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_lcm_command[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_histogram[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_can_driver[1]_include.cmake")
include("/work/wt-robust/build2/tests/runtime/test_shipped_configs[1]_include.cmake")
set_directory_properties(PROPERTIES LABELS "runtime")
