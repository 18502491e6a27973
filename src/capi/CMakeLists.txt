# pihyst::capi: the C API (include/pihyst/pihyst.h), a shared library, libpihyst, for C,
# MATLAB, LabVIEW and other callers; it links the model-file loader (pihyst::io) and the
# core inside it, so a C program needs -lpihyst alone (pkg-config module pihyst).
add_library(pihyst_capi SHARED c_api.cpp)
add_library(pihyst::capi ALIAS pihyst_capi)
set_target_properties(pihyst_capi PROPERTIES OUTPUT_NAME pihyst EXPORT_NAME capi
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                      VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
set_property(TARGET pihyst_io PROPERTY POSITION_INDEPENDENT_CODE ON)  # linked into this shared library
target_compile_definitions(pihyst_capi PRIVATE PIHYST_CAPI_BUILD)
target_compile_options(pihyst_capi PRIVATE ${PIHYST_WARNINGS})
target_include_directories(pihyst_capi PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(pihyst_capi PRIVATE pihyst::io)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  # Only the C functions are the library's interface: pihyst::io's C++ symbols stay inside.
  target_link_options(pihyst_capi PRIVATE -Wl,--exclude-libs,ALL)
endif()
