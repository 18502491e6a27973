# pihyst::can: the SocketCAN backend (docs/can-protocol.md): transports and the driver.
pihyst_add_library(can can_socket.cpp can_driver.cpp)
target_link_libraries(pihyst_can PUBLIC pihyst::runtime)
