find_package(benchmark REQUIRED)

add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE pihyst::core benchmark::benchmark)

# Instruction counts per sample under callgrind (bench/instructions.sh).
add_executable(bench_instructions bench_instructions.cpp)
target_link_libraries(bench_instructions PRIVATE pihyst::core)

if(PIHYST_BUILD_TESTS)
  # Benchmarks are never timed tests: CI runs each once, briefly, so they cannot rot.
  add_test(NAME Bench.CoreRunsOnce COMMAND bench_core --benchmark_min_time=0.001)
  add_test(NAME Bench.InstructionsDriverRuns COMMAND bench_instructions singularity-free 12 1000)
endif()
