# The compiled libraries, one per concern. Each target has one folder on each side
# (include/pihyst/<name>/ and src/<name>/) and one namespace, pihyst::<name>:
#
#   pihyst::driver   the I/O driver interface and ConfigError (header-only)      core, text
#   pihyst::io       loaders and writers: model file, CSV, input files, atomic   core, text, nlohmann_json
#                    files, preview JSON, TOML text (toml++ private)
#   pihyst::runtime  the loop, ring, histogram, sim plant, trajectories, the     driver, io, Threads
#                    loop's compensator, stats JSON
#   pihyst::can      SocketCAN driver, transports and protocol                  driver
#   pihyst::daq      analog-channel driver over the ChannelLayer seam           driver
#   pihyst::iio      the IIO channel layer (libiio; optional, pkg-config)       daq, libiio
#   pihyst::comedi   the Comedi channel layer (comedilib; optional, pkg-config) daq, comedilib
#   pihyst::lcm      trace publisher, command decoding, lcm-gen types            runtime, LCM
#   pihyst::ffctl    ffctl's configuration and engine                            runtime, can, lcm (toml++ private)
#   pihyst::tools    plan, simulate, info                                        io (offline private)
#   pihyst::repro    the paper's simulations, Table II and feedback on the       runtime, io (offline, identify private)
#                    simulated plant, and their JSON
#   pihyst::identify_tool  `pihyst identify` without its files                   io, identify
#   pihyst::capi     the C API (pihyst/pihyst.h): shared libpihyst               io (private)
#
# pihyst::offline (src/offline, top-level CMakeLists.txt) is built also without the apps.
# The Python module (PIHYST_BUILD_PYTHON, python/) needs io, runtime, tools, repro and
# identify_tool only: can, lcm and ffctl are built with the apps.
#
# ffctl (and ffcan-sim) need neither Eigen nor NLopt: only pihyst::repro and
# pihyst::identify_tool link pihyst::identify (tests/process:
# Layering.FfctlBuildsWithoutEigenAndNLopt).
find_package(tomlplusplus REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

function(pihyst_add_library name)
  add_library(pihyst_${name} STATIC ${ARGN})
  add_library(pihyst::${name} ALIAS pihyst_${name})
  target_compile_options(pihyst_${name} PRIVATE ${PIHYST_WARNINGS})
endfunction()

# pihyst::driver: header-only (include/pihyst/driver); no sources of its own.
add_library(pihyst_driver INTERFACE)
add_library(pihyst::driver ALIAS pihyst_driver)
target_link_libraries(pihyst_driver INTERFACE pihyst::core pihyst::text)

add_subdirectory(io)
add_subdirectory(runtime)
if(PIHYST_BUILD_APPS)
  add_subdirectory(capi)
  add_subdirectory(can)
  add_subdirectory(daq)
  # The IIO backend: optional (PIHYST_WITH_IIO=AUTO finds libiio through pkg-config; OFF
  # builds ffctl without it, ON requires it).
  set(PIHYST_WITH_IIO AUTO CACHE STRING "Build the IIO backend (libiio): AUTO, ON or OFF")
  if(NOT PIHYST_WITH_IIO STREQUAL "OFF")
    find_package(PkgConfig)
    if(PKG_CONFIG_FOUND)
      if(PIHYST_WITH_IIO STREQUAL "ON")
        pkg_check_modules(LIBIIO REQUIRED IMPORTED_TARGET libiio)
      else()
        pkg_check_modules(LIBIIO IMPORTED_TARGET libiio)
      endif()
    elseif(PIHYST_WITH_IIO STREQUAL "ON")
      message(FATAL_ERROR "PIHYST_WITH_IIO=ON needs pkg-config and libiio (libiio-dev)")
    endif()
    if(LIBIIO_FOUND)
      add_subdirectory(iio)
    endif()
  endif()
  if(NOT TARGET pihyst_iio)
    message(STATUS "pihyst: no libiio (PIHYST_WITH_IIO=${PIHYST_WITH_IIO}): ffctl is built without the IIO backend")
  endif()
  # The Comedi backend: the same, with comedilib (PIHYST_WITH_COMEDI).
  set(PIHYST_WITH_COMEDI AUTO CACHE STRING "Build the Comedi backend (comedilib): AUTO, ON or OFF")
  if(NOT PIHYST_WITH_COMEDI STREQUAL "OFF")
    find_package(PkgConfig)
    if(PKG_CONFIG_FOUND)
      if(PIHYST_WITH_COMEDI STREQUAL "ON")
        pkg_check_modules(COMEDILIB REQUIRED IMPORTED_TARGET comedilib)
      else()
        pkg_check_modules(COMEDILIB IMPORTED_TARGET comedilib)
      endif()
    elseif(PIHYST_WITH_COMEDI STREQUAL "ON")
      message(FATAL_ERROR "PIHYST_WITH_COMEDI=ON needs pkg-config and comedilib (libcomedi-dev)")
    endif()
    if(COMEDILIB_FOUND)
      add_subdirectory(comedi)
    endif()
  endif()
  if(NOT TARGET pihyst_comedi)
    message(STATUS "pihyst: no comedilib (PIHYST_WITH_COMEDI=${PIHYST_WITH_COMEDI}): ffctl is built without the Comedi backend")
  endif()
  add_subdirectory(lcm)
  add_subdirectory(ffctl)
endif()
if(PIHYST_BUILD_IDENTIFY)
  add_subdirectory(tools)
  add_subdirectory(repro)
  add_subdirectory(identify_tool)
endif()
