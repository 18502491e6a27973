# libFuzzer targets (clang): configure with CXX=clang++ -DPIHYST_FUZZ=ON; tests/fuzz/run.sh does.
foreach(target model_file csv ffctl_config lcm_command can_frame)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE pihyst::runtime)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_${target} PRIVATE PIHYST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
