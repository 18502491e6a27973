# pihyst::offline: off-line helpers for whole trajectories (standard library only). Added
# by the top-level CMakeLists.txt, not src/: the core tests link it in cross builds too.
add_library(pihyst_offline STATIC trajectory_tools.cpp)
add_library(pihyst::offline ALIAS pihyst_offline)
target_link_libraries(pihyst_offline PUBLIC pihyst_core)
target_compile_options(pihyst_offline PRIVATE ${PIHYST_WARNINGS})
