# Tests by layer: core/ (header-only library), identify/ (identification, Table II),
# runtime/ (loaders, loop, drivers, ffctl configuration), process/ (tests that run the
# programs: pihyst, ffctl, ffcan-sim, the bad-input table, the installed package),
# embedded/ (firmware builds), fuzz/ (libFuzzer targets, tests/fuzz/run.sh). Shared test
# headers are in support/.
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
if(PIHYST_BUILD_APPS)
  find_package(nlohmann_json 3.10 REQUIRED)
endif()

# pihyst_add_test(NAME <executable> SOURCES <file>... [LIBS <target>...]
#                 [PROGRAMS <target>...] [DEFINITIONS <name=value>...] [LABELS <label>])
# One GoogleTest executable linked with pihyst::core, GTest::gtest_main and LIBS, its cases
# discovered into ctest and labelled with the folder's layer (core, identify, runtime,
# process) plus LABELS. PROGRAMS are the executables the test runs as processes (built
# before it). A test whose LIBS or PROGRAMS this configuration does not build (e.g. the
# runtime with PIHYST_BUILD_APPS=OFF, identification in the cross build) is left out, and
# the configure step lists it.
function(pihyst_add_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LIBS;PROGRAMS;DEFINITIONS;LABELS" ${ARGN})
  if(NOT T_NAME OR NOT T_SOURCES OR T_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "pihyst_add_test(NAME <name> SOURCES <files>...): got ${ARGN}")
  endif()
  foreach(dep IN LISTS T_LIBS T_PROGRAMS)
    if(NOT TARGET ${dep})
      set_property(GLOBAL APPEND PROPERTY PIHYST_TESTS_LEFT_OUT "${T_NAME} (no ${dep})")
      return()
    endif()
  endforeach()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE pihyst::core GTest::gtest_main ${T_LIBS})
  target_compile_options(${T_NAME} PRIVATE ${PIHYST_WARNINGS})
  target_include_directories(${T_NAME} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PIHYST_TEST_SUPPORT_DIR})
  target_compile_definitions(${T_NAME} PRIVATE PIHYST_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${T_DEFINITIONS})
  if(T_PROGRAMS)
    add_dependencies(${T_NAME} ${T_PROGRAMS})
  endif()
  if(T_LABELS)
    list(LENGTH T_LABELS n)
    if(n GREATER 1)  # gtest discovery splits a list-valued property into separate arguments
      message(FATAL_ERROR "pihyst_add_test(${T_NAME}): one LABELS value (besides the folder's layer)")
    endif()
    gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
  else()
    gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()
set(PIHYST_TEST_SUPPORT_DIR ${CMAKE_CURRENT_SOURCE_DIR}/support)

# Every test is labelled with its folder: ctest -L core, -L process, ...
foreach(layer core identify runtime process embedded)
  add_subdirectory(${layer})
  set_property(DIRECTORY ${layer} PROPERTY LABELS ${layer})
endforeach()

if(TARGET pihyst_capi)
  add_subdirectory(capi)  # a C program (C is enabled with the C API, top-level CMakeLists.txt)
endif()

get_property(left_out GLOBAL PROPERTY PIHYST_TESTS_LEFT_OUT)
if(left_out)
  list(JOIN left_out ", " left_out)
  message(STATUS "pihyst tests not built in this configuration: ${left_out}")
endif()
