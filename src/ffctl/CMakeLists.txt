# pihyst::ffctl: ffctl's configuration file (one key table) and its engine (driver,
# compensator, loop, publisher; the summary and its JSON). apps/ffctl adds the command
# line and the signals.

# The embedded default configuration (configs/sim.toml and the model it names).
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

pihyst_add_library(ffctl ffctl_config.cpp ffctl.cpp ${PIHYST_EMBED_HPP})
target_include_directories(pihyst_ffctl PRIVATE ${PROJECT_BINARY_DIR}/embedded)
target_link_libraries(pihyst_ffctl PUBLIC pihyst::runtime pihyst::can pihyst::daq pihyst::lcm PRIVATE tomlplusplus::tomlplusplus)
# backend.kind = "iio" where libiio was found (src/CMakeLists.txt); refused, saying so, without it.
if(TARGET pihyst_iio)
  target_link_libraries(pihyst_ffctl PRIVATE pihyst::iio)
  target_compile_definitions(pihyst_ffctl PRIVATE PIHYST_HAVE_IIO=1)
endif()
if(TARGET pihyst_comedi)
  target_link_libraries(pihyst_ffctl PRIVATE pihyst::comedi)
  target_compile_definitions(pihyst_ffctl PRIVATE PIHYST_HAVE_COMEDI=1)
endif()
