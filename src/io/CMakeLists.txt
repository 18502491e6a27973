# pihyst::io: the non-real-time loaders (model file, CSV, atomic file) and the TOML text
# helpers (toml_text.hpp, private to the library's sources: ffctl's configuration uses it).
pihyst_add_library(io atomic_file.cpp csv.cpp input_file.cpp model_file.cpp)
target_link_libraries(pihyst_io PUBLIC pihyst::core nlohmann_json::nlohmann_json PRIVATE tomlplusplus::tomlplusplus)
