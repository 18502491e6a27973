find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# The pihyst tool: planning (pihyst::tools), the paper's runs (pihyst::repro) and identification (pihyst::identify_tool).
if(TARGET pihyst_tools)
  add_executable(pihyst_cli pihyst/main.cpp pihyst/plot.cpp pihyst/identify_command.cpp pihyst/table2_command.cpp)
  set_target_properties(pihyst_cli PROPERTIES OUTPUT_NAME pihyst)
  target_link_libraries(pihyst_cli PRIVATE pihyst::tools pihyst::repro pihyst::identify_tool CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_options(pihyst_cli PRIVATE ${PIHYST_WARNINGS})
  target_compile_definitions(pihyst_cli PRIVATE
    PIHYST_SOURCE_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/python/pihyst_plot.py"
    PIHYST_INSTALLED_PLOT_SCRIPT="../${CMAKE_INSTALL_DATADIR}/pihyst/pihyst_plot.py")
  if(PIHYST_INSTALL)
    install(TARGETS pihyst_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endif()

if(PIHYST_INSTALL)
  install(FILES ${PROJECT_SOURCE_DIR}/python/pihyst_plot.py ${PROJECT_SOURCE_DIR}/python/ffctl_plot.py
          DESTINATION ${CMAKE_INSTALL_DATADIR}/pihyst)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/pihyst/configs)
  # the reference the configurations, messages and configs/ffctl.service point at
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/pihyst/docs)
endif()

add_executable(ffctl ffctl/main.cpp)
# The daemon links neither Eigen nor NLopt (pihyst::ffctl does not link pihyst::identify).
target_link_libraries(ffctl PRIVATE pihyst::ffctl CLI11::CLI11)
target_compile_options(ffctl PRIVATE ${PIHYST_WARNINGS})
if(PIHYST_INSTALL)
  install(TARGETS ffctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# The CAN device simulator: SimPlant behind the CAN protocol (docs/can-protocol.md).
add_executable(ffcan-sim ffcan-sim/main.cpp)
target_link_libraries(ffcan-sim PRIVATE pihyst::ffctl CLI11::CLI11)
target_compile_options(ffcan-sim PRIVATE ${PIHYST_WARNINGS})
if(PIHYST_INSTALL)
  install(TARGETS ffcan-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# apps/cli_values.hpp: the command-line value checks every program shares.
foreach(app pihyst_cli ffctl ffcan-sim)
  if(TARGET ${app})  # pihyst_cli is absent in a build without identification
    target_include_directories(${app} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
endforeach()

# The IIO device simulator: SimPlant between a D/A and an A/D, over iiod's protocol
# (needs no libiio itself; libiio's clients talk to it).
add_executable(iio-sim iio-sim/main.cpp)
target_link_libraries(iio-sim PRIVATE pihyst::ffctl CLI11::CLI11)
target_compile_options(iio-sim PRIVATE ${PIHYST_WARNINGS})
target_include_directories(iio-sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(PIHYST_INSTALL)
  install(TARGETS iio-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
