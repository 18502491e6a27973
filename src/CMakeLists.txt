find_package(tomlplusplus REQUIRED)

# Loaders, planning and paper reproductions for the programs (not real-time).
add_library(pihyst_runtime STATIC model_file.cpp csv.cpp plan.cpp repro.cpp trajectory_tools.cpp)
add_library(pihyst::runtime ALIAS pihyst_runtime)
target_link_libraries(pihyst_runtime PUBLIC pihyst::core PRIVATE tomlplusplus::tomlplusplus)
target_compile_options(pihyst_runtime PRIVATE ${PIHYST_WARNINGS})
