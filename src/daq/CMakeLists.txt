# pihyst::daq: the analog-channel driver (scaling, range checks, time-outs, timestamps)
# over the ChannelLayer seam that the DAQ stacks (pihyst::iio) implement.
pihyst_add_library(daq analog_driver.cpp)
target_link_libraries(pihyst_daq PUBLIC pihyst::driver)
