# pihyst::comedi: the Comedi channel layer (comedilib) behind pihyst::daq's analog driver.
# Built where pkg-config finds comedilib (Debian: libcomedi-dev); ffctl builds without it.
pihyst_add_library(comedi comedi_channel_layer.cpp)
target_link_libraries(pihyst_comedi PUBLIC pihyst::daq PRIVATE PkgConfig::COMEDILIB)
