find_package(benchmark REQUIRED)

if(PIHYST_BUILD_IDENTIFY)
  add_executable(bench_identify bench_identify.cpp)
  target_link_libraries(bench_identify PRIVATE pihyst::identify benchmark::benchmark)
  target_compile_options(bench_identify PRIVATE ${PIHYST_WARNINGS})
endif()
