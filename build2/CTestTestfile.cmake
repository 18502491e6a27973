# CMake generated Testfile for 
# Source directory: /work/wt-robust
# Build directory: /work/wt-robust/build2
# 
# This file includes the relevant testing commands required for 
# testing this directory and lists subdirectories to be tested as well.
subdirs("src")
subdirs("apps")
subdirs("tests")
subdirs("bench")
