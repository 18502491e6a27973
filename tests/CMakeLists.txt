find_package(GTest REQUIRED)
include(GoogleTest)

# pihyst_test(<name> [LIBS ...]): tests/<name>.cpp as its own executable, cases discovered.
function(pihyst_test name)
  cmake_parse_arguments(T "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE pihyst::core GTest::gtest_main ${T_LIBS})
  target_compile_options(${name} PRIVATE ${PIHYST_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE PIHYST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

pihyst_test(test_play_operator)
pihyst_test(test_dead_zone)
pihyst_test(test_conditioning)
pihyst_test(test_classical_inverse)
pihyst_test(test_singularity_free)
pihyst_test(test_paper_reproduction)

pihyst_test(test_rate_dependent)
if(PIHYST_BUILD_IDENTIFY)
  pihyst_test(test_identify LIBS pihyst::identify)
endif()

# The core headers must build for firmware: no exceptions, no RTTI.
add_executable(test_core_no_exceptions core_no_exceptions.cpp)
target_link_libraries(test_core_no_exceptions PRIVATE pihyst::core)
target_compile_options(test_core_no_exceptions PRIVATE -fno-exceptions -fno-rtti ${PIHYST_WARNINGS} -Werror)
add_test(NAME CoreNoExceptions.BuildsAndRuns COMMAND test_core_no_exceptions)

if(PIHYST_BUILD_APPS)
  find_package(nlohmann_json 3.10 REQUIRED)
  pihyst_test(test_model_file LIBS pihyst_runtime)
  pihyst_test(test_csv LIBS pihyst_runtime)
  pihyst_test(test_model_file_rate LIBS pihyst_runtime)
  pihyst_test(test_preview LIBS pihyst_runtime)
  pihyst_test(test_compensator LIBS pihyst_runtime)
  pihyst_test(test_cli LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(test_cli PRIVATE PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")
  add_dependencies(test_cli pihyst_cli)
  if(PIHYST_BUILD_IDENTIFY)
    pihyst_test(test_cli_identify LIBS nlohmann_json::nlohmann_json)
    target_compile_definitions(test_cli_identify PRIVATE PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")
    add_dependencies(test_cli_identify pihyst_cli)
  endif()
endif()

# A consumer project builds against the installed package (find_package(pihyst CONFIG)).
if(PIHYST_INSTALL)
  add_test(NAME Package.ConsumerBuildsAgainstInstall
    COMMAND ${CMAKE_COMMAND}
      -DPIHYST_BINARY_DIR=${PROJECT_BINARY_DIR}
      -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer-test
      -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
      -DPIHYST_EXPECT_IDENTIFY=${PIHYST_BUILD_IDENTIFY}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
endif()
