if(CMAKE_CROSSCOMPILING)
  # Debian's googletest sources (libgtest-dev ships them), built with the cross compiler;
  # the tests then run under CMAKE_CROSSCOMPILING_EMULATOR.
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
else()
  find_package(GTest REQUIRED)
endif()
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
# These two need the off-line trajectory helpers only (also in the cross build).
pihyst_test(test_compensator)
pihyst_test(test_preview)
target_sources(test_compensator PRIVATE ${PROJECT_SOURCE_DIR}/src/trajectory_tools.cpp)
target_sources(test_preview PRIVATE ${PROJECT_SOURCE_DIR}/src/trajectory_tools.cpp)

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
  pihyst_test(test_cli LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(test_cli PRIVATE PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")
  add_dependencies(test_cli pihyst_cli)
  if(PIHYST_BUILD_IDENTIFY)
    pihyst_test(test_cli_identify LIBS pihyst_runtime nlohmann_json::nlohmann_json)
    target_compile_definitions(test_cli_identify PRIVATE PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")
    add_dependencies(test_cli_identify pihyst_cli)
  endif()
endif()

# The core compensator as Cortex-M4F firmware: no exceptions, no RTTI, no heap.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME Embedded.CortexM4NoHeap
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/embedded/cortex_m4.sh ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cortex-m4)
  set_tests_properties(Embedded.CortexM4NoHeap PROPERTIES SKIP_RETURN_CODE 77)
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

if(PIHYST_BUILD_APPS)
  pihyst_test(test_sim_plant LIBS pihyst_runtime)
  pihyst_test(test_spsc_ring LIBS pihyst_runtime)
endif()
if(PIHYST_BUILD_APPS)
  pihyst_test(test_trajectory LIBS pihyst_runtime)
endif()
if(PIHYST_BUILD_APPS)
  pihyst_test(test_loop LIBS pihyst_runtime)
endif()
if(PIHYST_BUILD_APPS)
  pihyst_test(test_ffctl_config LIBS pihyst_runtime)
  pihyst_test(test_lcm_command LIBS pihyst_runtime)
endif()
if(PIHYST_BUILD_APPS)
  set(PIHYST_VENV_PYTHON "${PROJECT_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH
      "Python with LCM's Python package (scripts/setup.sh creates .venv)")
  add_executable(lcm_trace_listener lcm_trace_listener.cpp)
  target_link_libraries(lcm_trace_listener PRIVATE pihyst_lcm)
  target_compile_options(lcm_trace_listener PRIVATE ${PIHYST_WARNINGS})
  pihyst_test(test_ffctl LIBS pihyst_runtime pihyst_lcm nlohmann_json::nlohmann_json)
  target_compile_definitions(test_ffctl PRIVATE
    PIHYST_FFCTL="$<TARGET_FILE:ffctl>"
    PIHYST_LISTENER="$<TARGET_FILE:lcm_trace_listener>"
    PIHYST_VENV_PYTHON="${PIHYST_VENV_PYTHON}"
    PIHYST_LCM_PY_DIR="${PROJECT_BINARY_DIR}/lcm_gen/python")
  add_dependencies(test_ffctl ffctl lcm_trace_listener)
  # Issue 7's bad-input table: both programs as processes on malformed input.
  pihyst_test(test_bad_input LIBS pihyst_lcm nlohmann_json::nlohmann_json)
  target_compile_definitions(test_bad_input PRIVATE
    PIHYST_CLI="$<TARGET_FILE:pihyst_cli>"
    PIHYST_FFCTL="$<TARGET_FILE:ffctl>")
  add_dependencies(test_bad_input pihyst_cli ffctl)
endif()
if(PIHYST_BUILD_APPS)
  pihyst_test(test_histogram LIBS pihyst_runtime)
  if(PIHYST_BUILD_IDENTIFY)
    pihyst_test(test_table2 LIBS pihyst_table2)
  endif()
endif()
# The CAN protocol codec: header only, no I/O.
pihyst_test(test_can_protocol)
if(PIHYST_BUILD_APPS)
  # The SocketCAN driver over socketpair(AF_UNIX, SOCK_SEQPACKET).
  pihyst_test(test_can_driver LIBS pihyst_runtime)
endif()
if(PIHYST_BUILD_APPS)
  # ffctl (CAN backend) and ffcan-sim as two processes over unix:PATH.
  pihyst_test(test_ffcan_sim LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(test_ffcan_sim PRIVATE PIHYST_FFCTL="$<TARGET_FILE:ffctl>"
                                                    PIHYST_FFCAN_SIM="$<TARGET_FILE:ffcan-sim>")
  add_dependencies(test_ffcan_sim ffctl ffcan-sim)
endif()
