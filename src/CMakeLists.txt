# The compiled libraries, one per concern (see each folder's CMakeLists.txt):
#
#   pihyst::io       loaders: model file, CSV, atomic file, TOML text     core, nlohmann_json (toml++ private)
#   pihyst::runtime  driver interface, loop, ring, histogram, sim plant,  io, Threads
#                    trajectories, the loop's compensator, stats JSON
#   pihyst::can      SocketCAN driver and transports                      runtime
#   pihyst::lcm      trace publisher, command decoding, lcm-gen types     runtime, LCM
#   pihyst::ffctl    ffctl's configuration and engine                     runtime, can, lcm (toml++ private)
#   pihyst::tools    plan, simulate, info, paper reproductions, Table II  runtime, trajectory_tools (identify private)
#   pihyst::identify_tool  `pihyst identify` without its files             io, identify
#
# The Python module (PIHYST_BUILD_PYTHON, python/) needs io, runtime, tools and
# identify_tool only: can, lcm and ffctl are built with the apps.
#
# ffctl (and ffcan-sim) need neither Eigen nor NLopt: only pihyst::tools links
# pihyst::identify (tests/process: Layering.FfctlBuildsWithoutEigenAndNLopt), and the
# pihyst tool (apps/pihyst).
find_package(tomlplusplus REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

function(pihyst_add_library name)
  add_library(pihyst_${name} STATIC ${ARGN})
  add_library(pihyst::${name} ALIAS pihyst_${name})
  target_compile_options(pihyst_${name} PRIVATE ${PIHYST_WARNINGS})
endfunction()

add_subdirectory(io)
add_subdirectory(runtime)
if(PIHYST_BUILD_APPS)
  add_subdirectory(can)
  add_subdirectory(lcm)
  add_subdirectory(ffctl)
endif()
if(PIHYST_BUILD_IDENTIFY)
  add_subdirectory(tools)
endif()
