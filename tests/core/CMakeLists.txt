# The header-only library (pihyst::core); also cross-built for aarch64 (scripts/cross.sh).
pihyst_add_test(NAME test_play_operator SOURCES test_play_operator.cpp)
pihyst_add_test(NAME test_dead_zone SOURCES test_dead_zone.cpp)
pihyst_add_test(NAME test_conditioning SOURCES test_conditioning.cpp)
pihyst_add_test(NAME test_classical_inverse SOURCES test_classical_inverse.cpp)
pihyst_add_test(NAME test_singularity_free SOURCES test_singularity_free.cpp)
pihyst_add_test(NAME test_paper_reproduction SOURCES test_paper_reproduction.cpp)
# The preview tests take their targets from the off-line trajectory helpers.
pihyst_add_test(NAME test_compensator SOURCES test_compensator.cpp LIBS pihyst::trajectory_tools)
pihyst_add_test(NAME test_preview SOURCES test_preview.cpp LIBS pihyst::trajectory_tools)
pihyst_add_test(NAME test_rate_dependent SOURCES test_rate_dependent.cpp)
pihyst_add_test(NAME test_documented_numbers SOURCES test_documented_numbers.cpp LIBS pihyst::trajectory_tools)
