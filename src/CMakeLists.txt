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
#   pihyst::repro    the paper's simulations, Table II, feedback and XY on the  runtime, io (offline, identify, identify_tool private)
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

# A DAQ backend over a C library found through pkg-config: <option> AUTO (built when
# pkg-config finds <module>), ON (required) or OFF (ffctl is built without it); the found
# library is the imported target PkgConfig::<prefix>, and src/<subdir> builds pihyst_<subdir>.
function(pihyst_optional_backend option what module prefix subdir package)
  set(${option} AUTO CACHE STRING "Build the ${what} backend (${module}): AUTO, ON or OFF")
  if(NOT ${option} STREQUAL "OFF")
    find_package(PkgConfig)
    if(PKG_CONFIG_FOUND)
      if(${option} STREQUAL "ON")
        pkg_check_modules(${prefix} REQUIRED IMPORTED_TARGET ${module})
      else()
        pkg_check_modules(${prefix} IMPORTED_TARGET ${module})
      endif()
    elseif(${option} STREQUAL "ON")
      message(FATAL_ERROR "${option}=ON needs pkg-config and ${module} (${package})")
    endif()
    if(${prefix}_FOUND)
      add_subdirectory(${subdir})
    endif()
  endif()
  if(NOT TARGET pihyst_${subdir})
    message(STATUS "pihyst: no ${module} (${option}=${${option}}): ffctl is built without the ${what} backend")
  endif()
endfunction()

add_subdirectory(io)
add_subdirectory(runtime)
if(PIHYST_BUILD_APPS)
  add_subdirectory(capi)
  add_subdirectory(can)
  add_subdirectory(daq)
  # The DAQ backends over libiio and comedilib: optional (pihyst_optional_backend above).
  pihyst_optional_backend(PIHYST_WITH_IIO IIO libiio LIBIIO iio libiio-dev)
  pihyst_optional_backend(PIHYST_WITH_COMEDI Comedi comedilib COMEDILIB comedi libcomedi-dev)
  add_subdirectory(lcm)
  add_subdirectory(ffctl)
endif()
if(PIHYST_BUILD_IDENTIFY)
  add_subdirectory(tools)
  add_subdirectory(repro)
  add_subdirectory(identify_tool)
endif()
