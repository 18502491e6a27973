# Firmware constraints. The core headers build and run with no exceptions and no RTTI
# (also in the aarch64 cross build).
add_executable(test_core_no_exceptions core_no_exceptions.cpp)
target_link_libraries(test_core_no_exceptions PRIVATE pihyst::core)
target_compile_options(test_core_no_exceptions PRIVATE -fno-exceptions -fno-rtti ${PIHYST_WARNINGS} -Werror)
add_test(NAME CoreNoExceptions.BuildsAndRuns COMMAND test_core_no_exceptions)

# The core compensator as Cortex-M4F firmware: no exceptions, no RTTI, no heap.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME Embedded.CortexM4NoHeap
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cortex_m4.sh ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cortex-m4)
  set_tests_properties(Embedded.CortexM4NoHeap PROPERTIES SKIP_RETURN_CODE 77)
endif()
