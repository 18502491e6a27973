# Tests that run the programs as processes: the pihyst CLI, ffctl (LCM inside a private
# network namespace), ffctl against ffcan-sim, the bad-input table, and a consumer project
# built against the installed package. soak.sh is the long run by hand.
pihyst_add_test(NAME test_cli SOURCES test_cli.cpp LIBS nlohmann_json::nlohmann_json
  PROGRAMS pihyst_cli DEFINITIONS PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")
pihyst_add_test(NAME test_cli_identify SOURCES test_cli_identify.cpp
  LIBS pihyst::io nlohmann_json::nlohmann_json
  PROGRAMS pihyst_cli DEFINITIONS PIHYST_CLI="$<TARGET_FILE:pihyst_cli>")

if(TARGET pihyst_lcm_types)
  set(PIHYST_VENV_PYTHON "${PROJECT_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH
      "Python with LCM's Python package (scripts/setup.sh creates .venv)")
  # Subscribes to ffctl's trace and status channels and prints what it received.
  add_executable(lcm_trace_listener lcm_trace_listener.cpp)
  target_link_libraries(lcm_trace_listener PRIVATE pihyst::lcm_types)
  target_compile_options(lcm_trace_listener PRIVATE ${PIHYST_WARNINGS})
endif()
pihyst_add_test(NAME test_ffctl SOURCES test_ffctl.cpp
  LIBS pihyst::ffctl nlohmann_json::nlohmann_json PROGRAMS ffctl lcm_trace_listener
  DEFINITIONS PIHYST_FFCTL="$<TARGET_FILE:ffctl>" PIHYST_LISTENER="$<TARGET_FILE:lcm_trace_listener>"
              PIHYST_VENV_PYTHON="${PIHYST_VENV_PYTHON}" PIHYST_LCM_PY_DIR="${PROJECT_BINARY_DIR}/lcm_gen/python")
# The bad-input table (docs/cli.md "Bad input"): both programs as processes on malformed input.
pihyst_add_test(NAME test_bad_input SOURCES test_bad_input.cpp
  LIBS pihyst::lcm_types nlohmann_json::nlohmann_json PROGRAMS pihyst_cli ffctl
  DEFINITIONS PIHYST_CLI="$<TARGET_FILE:pihyst_cli>" PIHYST_FFCTL="$<TARGET_FILE:ffctl>"
              PIHYST_HAVE_IIO=$<TARGET_EXISTS:pihyst_iio> PIHYST_HAVE_COMEDI=$<TARGET_EXISTS:pihyst_comedi>)
# ffctl (CAN backend) and ffcan-sim as two processes over unix:PATH.
pihyst_add_test(NAME test_ffcan_sim SOURCES test_ffcan_sim.cpp
  LIBS pihyst::ffctl nlohmann_json::nlohmann_json PROGRAMS ffctl ffcan-sim
  DEFINITIONS PIHYST_FFCTL="$<TARGET_FILE:ffctl>" PIHYST_FFCAN_SIM="$<TARGET_FILE:ffcan-sim>")

# A consumer project builds against the installed package (find_package(pihyst CONFIG)).
if(PIHYST_INSTALL)
  add_test(NAME Package.ConsumerBuildsAgainstInstall
    COMMAND ${CMAKE_COMMAND}
      -DPIHYST_BINARY_DIR=${PROJECT_BINARY_DIR}
      -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer-test
      -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
      -DPIHYST_EXPECT_IDENTIFY=${PIHYST_BUILD_IDENTIFY}
      -DPIHYST_EXPECT_IO=$<TARGET_EXISTS:pihyst_io>
      -DPIHYST_EXPECT_CAPI=$<TARGET_EXISTS:pihyst_capi>
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
endif()
# docs/ffctl.md's tables against ffctl --list-*, docs/model-file.md against the loader, the
# documented options against --help.
pihyst_add_test(NAME test_docs SOURCES test_docs.cpp PROGRAMS ffctl pihyst_cli ffcan-sim
  DEFINITIONS PIHYST_FFCTL="$<TARGET_FILE:ffctl>" PIHYST_CLI="$<TARGET_FILE:pihyst_cli>"
              PIHYST_FFCAN_SIM="$<TARGET_FILE:ffcan-sim>")

# ffctl and ffcan-sim build (and run) without Eigen3 and NLopt, and do not load NLopt;
# ffctl and iio-sim build without libiio (PIHYST_WITH_IIO=OFF) and ffctl then refuses kind = "iio".
if(TARGET ffctl)
  add_test(NAME Layering.FfctlBuildsWithoutEigenAndNLopt
    COMMAND ${CMAKE_COMMAND}
      -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/layering-test
      -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
      -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
      -DCOMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
      -DMAIN_FFCTL=$<TARGET_FILE:ffctl>
      -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/ffctl_without_identify.cmake)
  set_tests_properties(Layering.FfctlBuildsWithoutEigenAndNLopt PROPERTIES TIMEOUT 1800)
endif()

# The folders of include/pihyst/ and src/ against docs/library.md's table of libraries.
pihyst_add_test(NAME test_layout SOURCES test_layout.cpp)

# examples/cpp: each builds as its own program and runs (exit 0: it checked its own result).
foreach(ex 01_model_and_inverse 02_identify_from_csv 03_own_loop 04_feedback_with_ilc 05_deformable_mirror)
  set(libs pihyst::core)
  set(args "")
  if(ex STREQUAL "02_identify_from_csv")
    if(NOT TARGET pihyst_identify OR NOT TARGET pihyst_io)
      continue()
    endif()
    set(libs pihyst::identify pihyst::io)
  elseif(ex STREQUAL "04_feedback_with_ilc")
    if(NOT TARGET pihyst_runtime)
      continue()
    endif()
    set(libs pihyst::runtime)
    set(args ${PROJECT_SOURCE_DIR}/configs/models/feedback-identified-creep.toml)
  endif()
  add_executable(example_${ex} ${PROJECT_SOURCE_DIR}/examples/cpp/${ex}.cpp)
  target_link_libraries(example_${ex} PRIVATE ${libs})
  target_compile_options(example_${ex} PRIVATE ${PIHYST_WARNINGS})
  add_test(NAME Examples.${ex} COMMAND example_${ex} ${args} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(Examples.${ex} PROPERTIES LABELS process)
endforeach()
# examples/c: the deformable mirror through the C API (a C program linking libpihyst), and
# the three versions of it (C++, C, Python) agreeing on their error numbers.
if(TARGET pihyst_capi)
  add_executable(example_05_deformable_mirror_c ${PROJECT_SOURCE_DIR}/examples/c/05_deformable_mirror.c)
  target_link_libraries(example_05_deformable_mirror_c PRIVATE pihyst::capi m)
  add_test(NAME Examples.05_deformable_mirror_c COMMAND example_05_deformable_mirror_c
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(Examples.05_deformable_mirror_c PROPERTIES LABELS process)
  if(NOT CMAKE_CROSSCOMPILING)
    set(PIHYST_EXAMPLES_PYTHON "${PROJECT_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH
        "Python with the pihyst package (scripts/setup.sh creates .venv)")
    add_test(NAME Examples.DeformableMirrorVersionsAgree
             COMMAND ${PIHYST_EXAMPLES_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/mirror_versions_agree.py
                     $<TARGET_FILE:example_05_deformable_mirror> $<TARGET_FILE:example_05_deformable_mirror_c>
                     ${PROJECT_SOURCE_DIR}/examples/python/05_deformable_mirror.py
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(Examples.DeformableMirrorVersionsAgree PROPERTIES LABELS process)
  endif()
endif()
# ffctl (IIO backend, the real libiio client) and iio-sim as two processes over loopback TCP.
pihyst_add_test(NAME test_iio_sim SOURCES test_iio_sim.cpp
  LIBS pihyst::ffctl pihyst::lcm_types nlohmann_json::nlohmann_json PROGRAMS ffctl iio-sim
  DEFINITIONS PIHYST_FFCTL="$<TARGET_FILE:ffctl>" PIHYST_IIO_SIM="$<TARGET_FILE:iio-sim>")
