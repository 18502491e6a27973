# pihyst::lcm: the trace publisher thread and LCM command decoding, and the message types
# (lcm/*.lcm) generated at build time: C++ for the programs (pihyst::lcm_types), Python
# into build/lcm_gen/python.
find_package(PkgConfig REQUIRED)
# Debian's LCM 1.3.1 ships pkg-config only (and needs libglib2.0-dev).
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)

set(PIHYST_LCM_TYPES trace_batch_t loop_status_t command_t axis_trace_batch_t axis_status_t)
set(PIHYST_LCM_GEN_DIR ${PROJECT_BINARY_DIR}/lcm_gen)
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
add_custom_target(pihyst_lcm_gen DEPENDS ${lcm_outputs})
add_library(pihyst_lcm_types INTERFACE)
add_library(pihyst::lcm_types ALIAS pihyst_lcm_types)
add_dependencies(pihyst_lcm_types pihyst_lcm_gen)
# SYSTEM: the generated headers trip -Wconversion.
target_include_directories(pihyst_lcm_types SYSTEM INTERFACE ${PIHYST_LCM_GEN_DIR}/cpp)
target_link_libraries(pihyst_lcm_types INTERFACE PkgConfig::LCM)

pihyst_add_library(lcm lcm_publisher.cpp)
target_link_libraries(pihyst_lcm PUBLIC pihyst::runtime pihyst::lcm_types)
