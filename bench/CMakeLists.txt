find_package(benchmark REQUIRED)

add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE pihyst::core benchmark::benchmark)

# The compensator against the floor kernel (floor_kernel.hpp), ratios in one run.
add_executable(bench_floor bench_floor.cpp)
target_link_libraries(bench_floor PRIVATE pihyst::core benchmark::benchmark)


# Identification: 12 plays + 3 dead zones from 10^6 samples (issue 8), equation error and
# constrained; run by hand (build/bench/bench_identify), about 1 s.
if(PIHYST_BUILD_IDENTIFY)
  add_executable(bench_identify bench_identify.cpp)
  target_link_libraries(bench_identify PRIVATE pihyst::identify benchmark::benchmark)
  if(TARGET pihyst_identify_tool)  # identify --auto against one plain fit
    target_link_libraries(bench_identify PRIVATE pihyst::identify_tool)
    target_compile_definitions(bench_identify PRIVATE PIHYST_BENCH_AUTO=1)
  endif()
  target_compile_options(bench_identify PRIVATE ${PIHYST_WARNINGS})
endif()

# The tools' batch work (simulate, plan) on 10^6 samples: bench/python_speed.py compares
# the Python module with it.
if(TARGET pihyst_tools)
  add_executable(bench_tools bench_tools.cpp)
  target_link_libraries(bench_tools PRIVATE pihyst::tools benchmark::benchmark)
  target_compile_options(bench_tools PRIVATE ${PIHYST_WARNINGS})
  target_compile_definitions(bench_tools PRIVATE PIHYST_SEC3D_MODEL="${PROJECT_SOURCE_DIR}/configs/models/tan2009-sec3d.toml")
endif()

if(PIHYST_BUILD_TESTS)
  # Benchmarks are never timed tests: CI runs each once, briefly, so they cannot rot.
  add_test(NAME Bench.CoreRunsOnce COMMAND bench_core --benchmark_min_time=0.001)
  add_test(NAME Bench.FloorRunsOnce COMMAND bench_floor --benchmark_min_time=0.001)
  # bench/instructions.sh's count mode (the timed batch functions alone).
  add_test(NAME Bench.CountModeRuns COMMAND bench_core --count=rate:12 1024)
  add_test(NAME Bench.FloorCountModeRuns COMMAND bench_floor --count=floor:12 1024)
  if(TARGET bench_tools)
    add_test(NAME Bench.ToolsRunOnce COMMAND bench_tools --benchmark_min_time=0.001)
  endif()
endif()
