# pihyst::can: the SocketCAN backend (docs/can-protocol.md): transports, the protocol's
# codecs and the driver. It implements pihyst::driver's interface and uses nothing else.
pihyst_add_library(can can_socket.cpp can_driver.cpp)
target_link_libraries(pihyst_can PUBLIC pihyst::driver)
