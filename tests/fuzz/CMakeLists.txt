# libFuzzer targets (clang): configure with CXX=clang++ -DPIHYST_FUZZ=ON; tests/fuzz/run.sh does.
foreach(target model_file csv)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE pihyst::runtime)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
