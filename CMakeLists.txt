cmake_minimum_required(VERSION 3.21)
project(pihyst VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Prandtl-Ishlinskii hysteresis models, singularity-free inverses and real-time feed-forward control")

option(PIHYST_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(PIHYST_BUILD_APPS "Build the pihyst command-line tool and the runtime" ${PROJECT_IS_TOP_LEVEL})
option(PIHYST_INSTALL "Install and export the package" ${PROJECT_IS_TOP_LEVEL})
option(PIHYST_BUILD_BENCH "Build the microbenchmarks (Google Benchmark)" ${PROJECT_IS_TOP_LEVEL})
option(PIHYST_FUZZ "Build the libFuzzer targets (clang)" OFF)
# The Python module pihyst (python/, nanobind): `pip install .` (pyproject.toml) turns it
# on and the apps, tests, benchmarks and install rules off.
option(PIHYST_BUILD_PYTHON "Build the Python module (nanobind; needs Python 3.8+ and nanobind)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(PIHYST_BUILD_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # the static libraries are linked into the module, a shared object
endif()

include(GNUInstallDirs)

# e.g. -DPIHYST_SANITIZE=address,undefined or =thread (scripts/test.sh runs both).
set(PIHYST_SANITIZE "" CACHE STRING "Sanitizers for every target (-fsanitize=...)")
if(PIHYST_SANITIZE)
  add_compile_options(-fsanitize=${PIHYST_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${PIHYST_SANITIZE})
endif()

# --- pihyst::core: header-only, standard library only -------------------------------
add_library(pihyst_core INTERFACE)
add_library(pihyst::core ALIAS pihyst_core)
set_target_properties(pihyst_core PROPERTIES EXPORT_NAME core)
target_include_directories(pihyst_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(pihyst_core INTERFACE cxx_std_17)
# compensator_bank.hpp's AVX2 kernels (runtime dispatch) pass 32-byte vectors only between
# functions inlined into them; GCC's note that such a vector's calling convention differs
# without -mavx is moot there, and it cannot be silenced from the header (it is issued at
# the end of the translation unit).
target_compile_options(pihyst_core INTERFACE $<$<CXX_COMPILER_ID:GNU>:-Wno-psabi>)

# --- pihyst::text: header-only text helpers of the tools and loaders (numbers as text,
# number parsing, echoing input, method names, error text, a record's sample period).
# The standard library and core; std::string, so not for firmware.
add_library(pihyst_text INTERFACE)
add_library(pihyst::text ALIAS pihyst_text)
set_target_properties(pihyst_text PROPERTIES EXPORT_NAME text)
target_link_libraries(pihyst_text INTERFACE pihyst_core)

# --- pihyst::identify: header-only identification from measured data (+ Eigen, NLopt) --
# Off by default in cross builds (Eigen and NLopt live on the build machine only).
if(CMAKE_CROSSCOMPILING)
  set(PIHYST_IDENTIFY_DEFAULT OFF)
else()
  set(PIHYST_IDENTIFY_DEFAULT ON)
endif()
option(PIHYST_BUILD_IDENTIFY "Build and export pihyst::identify (needs Eigen3 and NLopt)" ${PIHYST_IDENTIFY_DEFAULT})
if(PIHYST_BUILD_APPS AND NOT PIHYST_BUILD_IDENTIFY)
  message(STATUS "PIHYST_BUILD_IDENTIFY=OFF: building ffctl and ffcan-sim, not the pihyst tool (it needs Eigen3, NLopt)")
endif()
if(PIHYST_BUILD_IDENTIFY)
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  find_package(NLopt REQUIRED)
  add_library(pihyst_identify INTERFACE)
  add_library(pihyst::identify ALIAS pihyst_identify)
  set_target_properties(pihyst_identify PROPERTIES EXPORT_NAME identify)
  target_link_libraries(pihyst_identify INTERFACE pihyst_core pihyst_text Eigen3::Eigen NLopt::nlopt)
endif()

# Warnings for our own compiled code (not pushed onto consumers of the INTERFACE target).
set(PIHYST_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion)

# --- pihyst::offline: off-line helpers for whole trajectories (standard library only;
# src/offline). The tools link it, and so do the core tests, also in cross builds without
# the runtime.
if(PIHYST_BUILD_APPS OR PIHYST_BUILD_TESTS OR PIHYST_BUILD_PYTHON)
  add_subdirectory(src/offline)
endif()

if(PIHYST_BUILD_PYTHON AND NOT PIHYST_BUILD_IDENTIFY)
  message(FATAL_ERROR "PIHYST_BUILD_PYTHON needs PIHYST_BUILD_IDENTIFY (Eigen3, NLopt)")
endif()
if(PIHYST_BUILD_APPS AND PIHYST_BUILD_TESTS)
  enable_language(C)  # the C API's test program (tests/capi)
endif()
if(PIHYST_BUILD_APPS OR PIHYST_BUILD_PYTHON)
  add_subdirectory(src)  # without the apps: only what the Python module needs
endif()
if(PIHYST_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(PIHYST_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(PIHYST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(PIHYST_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(PIHYST_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(PIHYST_INSTALL)
  include(CMakePackageConfigHelpers)
  # The header-only libraries: core (include/pihyst/*.hpp and control/), text and identify;
  # and pihyst::io (compiled: the model-file loader, CSV, outputs), so an installed program
  # reads the model files `pihyst identify` writes. The other compiled libraries' folders
  # stay in the build tree.
  install(DIRECTORY include/pihyst DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          PATTERN "driver" EXCLUDE PATTERN "runtime" EXCLUDE PATTERN "can" EXCLUDE
          PATTERN "lcm" EXCLUDE PATTERN "ffctl" EXCLUDE PATTERN "offline" EXCLUDE PATTERN "tools" EXCLUDE
          PATTERN "repro" EXCLUDE PATTERN "identify_tool" EXCLUDE)
  install(TARGETS pihyst_core pihyst_text EXPORT pihystTargets)
  set(PIHYST_CONFIG_IO OFF)
  if(TARGET pihyst_io)
    set_target_properties(pihyst_io PROPERTIES EXPORT_NAME io)
    install(TARGETS pihyst_io EXPORT pihystTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    set(PIHYST_CONFIG_IO ON)
  endif()
  if(PIHYST_BUILD_IDENTIFY)
    install(TARGETS pihyst_identify EXPORT pihystTargets)
  endif()
  # The C API: libpihyst (shared), its header pihyst/pihyst.h (with the headers above),
  # CMake target pihyst::capi and pkg-config module pihyst.
  set(PIHYST_CONFIG_CAPI OFF)
  if(TARGET pihyst_capi)
    install(TARGETS pihyst_capi EXPORT pihystTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
            ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
    file(RELATIVE_PATH PIHYST_PC_PREFIX_REL /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
    configure_file(cmake/pihyst.pc.in ${PROJECT_BINARY_DIR}/pihyst.pc @ONLY)
    install(FILES ${PROJECT_BINARY_DIR}/pihyst.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
    set(PIHYST_CONFIG_CAPI ON)
  endif()
  install(EXPORT pihystTargets NAMESPACE pihyst:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pihyst)
  set(PIHYST_CONFIG_IDENTIFY ${PIHYST_BUILD_IDENTIFY})
  configure_package_config_file(cmake/pihystConfig.cmake.in
    ${PROJECT_BINARY_DIR}/pihystConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pihyst)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/pihystConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${PROJECT_BINARY_DIR}/pihystConfig.cmake ${PROJECT_BINARY_DIR}/pihystConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pihyst)
endif()
