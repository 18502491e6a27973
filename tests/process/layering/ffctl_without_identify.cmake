# The daemon's layering (issue 12, part 4): ffctl and ffcan-sim link neither Eigen nor
# NLopt. Configures this source tree with PIHYST_BUILD_IDENTIFY=OFF and Eigen3 and NLopt
# made unfindable (CMAKE_DISABLE_FIND_PACKAGE_*), builds both programs there, and checks
# with ldd that neither they nor the main build's ffctl load libnlopt (Eigen is
# header-only: without its package its headers are not on the include path at all).
# The same build has no IIO and no Comedi backend (PIHYST_WITH_IIO=OFF, PIHYST_WITH_COMEDI=OFF,
# as where libiio-dev and libcomedi-dev are missing):
# ffctl and iio-sim build there, do not load libiio, and that ffctl refuses
# backend.kind = "iio" saying it was built without libiio.
file(REMOVE_RECURSE ${WORK_DIR})
set(launcher)
if(COMPILER_LAUNCHER)
  set(launcher -DCMAKE_CXX_COMPILER_LAUNCHER=${COMPILER_LAUNCHER})
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR} -G ${CMAKE_GENERATOR}
                        -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=${CXX_COMPILER} ${launcher}
                        -DPIHYST_BUILD_IDENTIFY=OFF -DCMAKE_DISABLE_FIND_PACKAGE_Eigen3=ON
                        -DCMAKE_DISABLE_FIND_PACKAGE_NLopt=ON -DPIHYST_BUILD_TESTS=OFF -DPIHYST_BUILD_BENCH=OFF
                        -DPIHYST_INSTALL=OFF -DPIHYST_WITH_IIO=OFF -DPIHYST_WITH_COMEDI=OFF
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc)
  message(FATAL_ERROR "configure without Eigen3 and NLopt failed: ${rc}\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR} --target ffctl ffcan-sim iio-sim
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc)
  message(FATAL_ERROR "ffctl / ffcan-sim do not build without Eigen3 and NLopt: ${rc}\n${out}\n${err}")
endif()
foreach(program ${WORK_DIR}/apps/ffctl ${WORK_DIR}/apps/iio-sim)
  execute_process(COMMAND ldd ${program} OUTPUT_VARIABLE libs)
  if(libs MATCHES "libiio|libcomedi")
    message(FATAL_ERROR "${program} (PIHYST_WITH_IIO=OFF, PIHYST_WITH_COMEDI=OFF) loads libiio or comedilib:\n${libs}")
  endif()
endforeach()
execute_process(COMMAND ${WORK_DIR}/apps/ffctl --config ${SOURCE_DIR}/configs/iio-sim.toml --duration 0.01
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR NOT err MATCHES "built without libiio")
  message(FATAL_ERROR "ffctl without libiio on backend.kind = \"iio\": exit ${rc}, expected 2 and 'built without libiio':\n${err}")
endif()
foreach(program ${WORK_DIR}/apps/ffctl ${WORK_DIR}/apps/ffcan-sim ${MAIN_FFCTL})
  if(NOT EXISTS ${program})
    message(FATAL_ERROR "${program} was not built")
  endif()
  execute_process(COMMAND ldd ${program} RESULT_VARIABLE rc OUTPUT_VARIABLE libs)
  if(rc)
    message(FATAL_ERROR "ldd ${program} failed: ${rc}")
  endif()
  if(libs MATCHES "nlopt")
    message(FATAL_ERROR "${program} loads NLopt:\n${libs}")
  endif()
endforeach()
# And the programs run: the embedded configuration, briefly.
execute_process(COMMAND ${WORK_DIR}/apps/ffctl --duration 0.01 RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc)
  message(FATAL_ERROR "ffctl (built without Eigen3 and NLopt) failed: ${rc}\n${err}")
endif()
message(STATUS "ffctl and ffcan-sim build and run without Eigen3 and NLopt; ffctl and iio-sim without libiio")
