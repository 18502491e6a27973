# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests/embedded
# Build directory: /work/wt-robust/build2/tests/embedded
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
add_test([=[CoreNoExceptions.BuildsAndRuns]=] "/work/wt-robust/build2/tests/embedded/test_core_no_exceptions")
set_tests_properties([=[CoreNoExceptions.BuildsAndRuns]=] PROPERTIES  _BACKTRACE_TRIPLES "/work/wt-robust/tests/embedded/CMakeLists.txt;6;add_test;/work/wt-robust/tests/embedded/CMakeLists.txt;0;")
add_test([=[Embedded.CortexM4NoHeap]=] "/work/wt-robust/tests/embedded/cortex_m4.sh" "/work/wt-robust" "/work/wt-robust/build2/tests/embedded/cortex-m4")
set_tests_properties([=[Embedded.CortexM4NoHeap]=] PROPERTIES  SKIP_RETURN_CODE "77" _BACKTRACE_TRIPLES "/work/wt-robust/tests/embedded/CMakeLists.txt;10;add_test;/work/wt-robust/tests/embedded/CMakeLists.txt;0;")
set_directory_properties(PROPERTIES LABELS "embedded")
