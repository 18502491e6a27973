# The C API (include/pihyst/pihyst.h, pihyst::capi) from a C program.
add_executable(test_c_api test_c_api.c)
set_target_properties(test_c_api PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(test_c_api PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(test_c_api PRIVATE pihyst::capi m)
add_test(NAME CApi.BankAndCompensatorFromC COMMAND test_c_api)
set_tests_properties(CApi.BankAndCompensatorFromC PROPERTIES LABELS "process")
