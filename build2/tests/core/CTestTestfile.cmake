# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests/core
# Build directory: /work/wt-robust/build2/tests/core
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
include("/work/wt-robust/build2/tests/core/test_play_operator[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_dead_zone[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_conditioning[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_classical_inverse[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_singularity_free[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_paper_reproduction[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_compensator[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_preview[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_rate_dependent[1]_include.cmake")
include("/work/wt-robust/build2/tests/core/test_documented_numbers[1]_include.cmake")
add_test([=[Readme.ExampleTracksTheIllConditionedPlant]=] "/work/wt-robust/build2/tests/core/test_readme_example")
set_tests_properties([=[Readme.ExampleTracksTheIllConditionedPlant]=] PROPERTIES  _BACKTRACE_TRIPLES "/work/wt-robust/tests/core/CMakeLists.txt;35;add_test;/work/wt-robust/tests/core/CMakeLists.txt;0;")
set_directory_properties(PROPERTIES LABELS "core")
