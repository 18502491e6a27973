# pihyst::io: the non-real-time loaders and writers (model file, CSV, input files, atomic
# file, preview JSON). toml_text.hpp is the TOML loaders' message helper: its users (io's
# model file, ffctl's configuration) link toml++ themselves.
pihyst_add_library(io atomic_file.cpp csv.cpp input_file.cpp model_file.cpp coupled_model_file.cpp)
target_link_libraries(pihyst_io PUBLIC pihyst::core pihyst::text nlohmann_json::nlohmann_json PRIVATE tomlplusplus::tomlplusplus)
