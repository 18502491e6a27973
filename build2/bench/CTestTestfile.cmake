# CMake generated Testfile for 
# Source directory: /work/wt-robust/bench
# Build directory: /work/wt-robust/build2/bench
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
add_test([=[Bench.CoreRunsOnce]=] "/work/wt-robust/build2/bench/bench_core" "--benchmark_min_time=0.001")
set_tests_properties([=[Bench.CoreRunsOnce]=] PROPERTIES  _BACKTRACE_TRIPLES "/work/wt-robust/bench/CMakeLists.txt;20;add_test;/work/wt-robust/bench/CMakeLists.txt;0;")
add_test([=[Bench.InstructionsDriverRuns]=] "/work/wt-robust/build2/bench/bench_instructions" "singularity-free" "12" "1000")
set_tests_properties([=[Bench.InstructionsDriverRuns]=] PROPERTIES  _BACKTRACE_TRIPLES "/work/wt-robust/bench/CMakeLists.txt;21;add_test;/work/wt-robust/bench/CMakeLists.txt;0;")
