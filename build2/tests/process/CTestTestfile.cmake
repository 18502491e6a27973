# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests/process
# Build directory: /work/wt-robust/build2/tests/process
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
include("/work/wt-robust/build2/tests/process/test_cli[1]_include.cmake")
include("/work/wt-robust/build2/tests/process/test_cli_identify[1]_include.cmake")
include("/work/wt-robust/build2/tests/process/test_ffctl[1]_include.cmake")
include("/work/wt-robust/build2/tests/process/test_bad_input[1]_include.cmake")
include("/work/wt-robust/build2/tests/process/test_ffcan_sim[1]_include.cmake")
include("/work/wt-robust/build2/tests/process/test_docs[1]_include.cmake")
add_test([=[Package.ConsumerBuildsAgainstInstall]=] "/usr/bin/cmake" "-DPIHYST_BINARY_DIR=/work/wt-robust/build2" "-DCONSUMER_SOURCE_DIR=/work/wt-robust/tests/process/consumer" "-DWORK_DIR=/work/wt-robust/build2/tests/process/consumer-test" "-DCMAKE_GENERATOR=Ninja" "-DPIHYST_EXPECT_IDENTIFY=ON" "-P" "/work/wt-robust/tests/process/consumer/run_consumer_test.cmake")
set_tests_properties([=[Package.ConsumerBuildsAgainstInstall]=] PROPERTIES  _BACKTRACE_TRIPLES "/work/wt-robust/tests/process/CMakeLists.txt;33;add_test;/work/wt-robust/tests/process/CMakeLists.txt;0;")
add_test([=[Layering.FfctlBuildsWithoutEigenAndNLopt]=] "/usr/bin/cmake" "-DSOURCE_DIR=/work/wt-robust" "-DWORK_DIR=/work/wt-robust/build2/tests/process/layering-test" "-DCMAKE_GENERATOR=Ninja" "-DCXX_COMPILER=/usr/bin/c++" "-DCOMPILER_LAUNCHER=ccache" "-DMAIN_FFCTL=/work/wt-robust/build2/apps/ffctl" "-P" "/work/wt-robust/tests/process/layering/ffctl_without_identify.cmake")
set_tests_properties([=[Layering.FfctlBuildsWithoutEigenAndNLopt]=] PROPERTIES  TIMEOUT "1800" _BACKTRACE_TRIPLES "/work/wt-robust/tests/process/CMakeLists.txt;50;add_test;/work/wt-robust/tests/process/CMakeLists.txt;0;")
set_directory_properties(PROPERTIES LABELS "process")
