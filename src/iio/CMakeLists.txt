# pihyst::iio: the IIO channel layer (libiio) behind pihyst::daq's analog driver. Built
# where pkg-config finds libiio (Debian: libiio-dev); ffctl builds without it.
pihyst_add_library(iio iio_channel_layer.cpp)
target_link_libraries(pihyst_iio PUBLIC pihyst::daq PRIVATE PkgConfig::LIBIIO)
