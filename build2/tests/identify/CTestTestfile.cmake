# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests/identify
# Build directory: /work/wt-robust/build2/tests/identify
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
include("/work/wt-robust/build2/tests/identify/test_identify[1]_include.cmake")
include("/work/wt-robust/build2/tests/identify/test_table2[1]_include.cmake")
include("/work/wt-robust/build2/tests/identify/test_table2_layouts[1]_include.cmake")
set_directory_properties(PROPERTIES LABELS "identify")
