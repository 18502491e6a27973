find_package(tomlplusplus REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
# Debian's LCM 1.3.1 ships pkg-config only (and needs libglib2.0-dev).
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)

# --- LCM message types: C++ and Python, generated at build time ----------------------
set(PIHYST_LCM_TYPES trace_batch_t loop_status_t command_t)
set(PIHYST_LCM_GEN_DIR ${PROJECT_BINARY_DIR}/lcm_gen)
set(PIHYST_LCM_PY_DIR ${PROJECT_BINARY_DIR}/lcm_gen/python PARENT_SCOPE)
set(lcm_outputs)
set(lcm_sources)
foreach(t ${PIHYST_LCM_TYPES})
  list(APPEND lcm_sources ${PROJECT_SOURCE_DIR}/lcm/${t}.lcm)
  list(APPEND lcm_outputs ${PIHYST_LCM_GEN_DIR}/cpp/pihyst_lcm/${t}.hpp
                          ${PIHYST_LCM_GEN_DIR}/python/pihyst_lcm/${t}.py)
endforeach()
add_custom_command(
  OUTPUT ${lcm_outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PIHYST_LCM_GEN_DIR}/cpp ${PIHYST_LCM_GEN_DIR}/python
  COMMAND ${LCM_GEN} --cpp --cpp-std c++11 --cpp-hpath ${PIHYST_LCM_GEN_DIR}/cpp ${lcm_sources}
  COMMAND ${LCM_GEN} --python --ppath ${PIHYST_LCM_GEN_DIR}/python ${lcm_sources}
  DEPENDS ${lcm_sources}
  COMMENT "lcm-gen: pihyst_lcm message types"
  VERBATIM)
add_custom_target(pihyst_lcm_types DEPENDS ${lcm_outputs})
add_library(pihyst_lcm INTERFACE)
add_dependencies(pihyst_lcm pihyst_lcm_types)
# SYSTEM: the generated headers trip -Wconversion.
target_include_directories(pihyst_lcm SYSTEM INTERFACE ${PIHYST_LCM_GEN_DIR}/cpp)
target_link_libraries(pihyst_lcm INTERFACE PkgConfig::LCM)

# Embedded default configuration for ffctl (configs/sim.toml and the model it names).
set(PIHYST_EMBED_HPP ${PROJECT_BINARY_DIR}/embedded/pihyst_embedded_configs.hpp)
add_custom_command(
  OUTPUT ${PIHYST_EMBED_HPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${PIHYST_EMBED_HPP}
          -DSIM=${PROJECT_SOURCE_DIR}/configs/sim.toml
          -DMODEL=${PROJECT_SOURCE_DIR}/configs/models/sim-identified-rate.toml
          -DMODEL_NAME=models/sim-identified-rate.toml
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_configs.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/configs/sim.toml ${PROJECT_SOURCE_DIR}/configs/models/sim-identified-rate.toml
          ${PROJECT_SOURCE_DIR}/cmake/embed_configs.cmake
  COMMENT "embedding configs/sim.toml"
  VERBATIM)

# Loaders, planning, paper reproductions, and the real-time runtime (driver interface,
# simulated plant, trajectories, loop, LCM tracing, ffctl configuration).
add_library(pihyst_runtime STATIC
  atomic_file.cpp model_file.cpp csv.cpp plan.cpp repro.cpp
  sim_plant.cpp can_socket.cpp can_driver.cpp trajectory.cpp rt_compensator.cpp loop.cpp
  lcm_publisher.cpp ffctl_config.cpp ffctl.cpp stats_json.cpp ${PIHYST_EMBED_HPP})
add_library(pihyst::runtime ALIAS pihyst_runtime)
target_include_directories(pihyst_runtime PRIVATE ${PROJECT_BINARY_DIR}/embedded)
target_link_libraries(pihyst_runtime PUBLIC pihyst::core pihyst::trajectory_tools Threads::Threads pihyst_lcm
                      nlohmann_json::nlohmann_json
                      PRIVATE tomlplusplus::tomlplusplus)
target_compile_options(pihyst_runtime PRIVATE ${PIHYST_WARNINGS})

# The paper's Table II on the simulated plant (pihyst repro table2): identification
# (Eigen, NLopt) + the loop, so a library of its own.
add_library(pihyst_table2 STATIC table2.cpp)
target_link_libraries(pihyst_table2 PUBLIC pihyst_runtime pihyst::identify)
target_compile_options(pihyst_table2 PRIVATE ${PIHYST_WARNINGS})
