# The Python module pihyst (docs/python.md): nanobind bindings of the library and of the
# tools' code paths (pihyst::tools, pihyst::repro, pihyst::identify_tool), so Python and the pihyst tool
# compute with the same functions. Built by `pip install .` (pyproject.toml, scikit-build-core)
# or with -DPIHYST_BUILD_PYTHON=ON (then `import pihyst` from build/python after
# copying python/pihyst/*.py next to the module: pip does that).
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
# nanobind of this interpreter, asked every configure (pip's isolated build environments
# move between builds that share build-python/)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE PIHYST_NANOBIND_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE nb_rc)
if(NOT nb_rc EQUAL 0)
  message(FATAL_ERROR "nanobind is not installed for ${Python_EXECUTABLE} (pip install nanobind)")
endif()
set(nanobind_DIR "${PIHYST_NANOBIND_DIR}" CACHE PATH "nanobind's CMake directory" FORCE)
find_package(nanobind CONFIG REQUIRED)
find_package(tomlplusplus REQUIRED)  # (imported targets are per directory: to bundle it below)

# One file per concept (src/bindings.hpp); -O3 as the tools, not -Os
nanobind_add_module(_pihyst NB_STATIC NOMINSIZE src/module.cpp src/common.cpp src/model.cpp src/compensator.cpp src/bank.cpp
  src/identify.cpp src/plant.cpp src/control.cpp src/repro.cpp)
target_link_libraries(_pihyst PRIVATE pihyst::tools pihyst::repro pihyst::identify_tool pihyst::offline)
target_compile_options(_pihyst PRIVATE ${PIHYST_WARNINGS} -Wno-shadow)

# The wheel carries the two shared libraries Debian has no static build of (NLopt, and
# toml++, which Debian builds as a shared library) next to the module, found through
# RPATH $ORIGIN: the wheel then needs only libstdc++, libm and libc from the system.
set_target_properties(_pihyst PROPERTIES INSTALL_RPATH "$ORIGIN" BUILD_WITH_INSTALL_RPATH OFF)
set(PIHYST_PYTHON_BUNDLE "")
foreach(dep NLopt::nlopt tomlplusplus::tomlplusplus)
  if(TARGET ${dep})
    get_target_property(type ${dep} TYPE)
    if(type STREQUAL "SHARED_LIBRARY" OR type STREQUAL "UNKNOWN_LIBRARY")
      set(loc "")
      foreach(prop IMPORTED_LOCATION_RELEASE IMPORTED_LOCATION_NONE IMPORTED_LOCATION)
        if(NOT loc)
          get_target_property(loc ${dep} ${prop})
        endif()
      endforeach()
      if(loc)
        list(APPEND PIHYST_PYTHON_BUNDLE "${loc}")
      endif()
    endif()
  endif()
endforeach()

install(TARGETS _pihyst LIBRARY DESTINATION pihyst)
install(DIRECTORY pihyst/ DESTINATION pihyst FILES_MATCHING PATTERN "*.py" PATTERN "py.typed" PATTERN "*.pyi")
# Each bundled library under its SONAME (the name the module's DT_NEEDED asks for).
foreach(lib ${PIHYST_PYTHON_BUNDLE})
  install(CODE "
    execute_process(COMMAND objdump -p \"${lib}\" OUTPUT_VARIABLE _dump)
    string(REGEX MATCH \"SONAME +([^ \\n]+)\" _m \"\${_dump}\")
    set(_soname \"\${CMAKE_MATCH_1}\")
    get_filename_component(_real \"${lib}\" REALPATH)
    file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/pihyst\" TYPE FILE FILES \"\${_real}\" RENAME \"\${_soname}\")
  ")
endforeach()

# Stubs (pihyst/_pihyst.pyi) by nanobind's stubgen, from the built module.
nanobind_add_stub(_pihyst_stub MODULE _pihyst OUTPUT _pihyst.pyi PYTHON_PATH $<TARGET_FILE_DIR:_pihyst>
                  DEPENDS _pihyst)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_pihyst.pyi DESTINATION pihyst)
