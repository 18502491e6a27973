# CMake generated Testfile for 
# Source directory: /work/wt-robust/tests
# Build directory: /work/wt-robust/build2/tests
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
subdirs("core")
subdirs("identify")
subdirs("runtime")
subdirs("process")
subdirs("embedded")
