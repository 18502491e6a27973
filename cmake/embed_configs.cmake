# Writes a header with the text of configs/sim.toml and the model file it names, as raw
# string literals, so that ffctl runs without any file installed.
file(READ ${SIM} sim_text)
file(READ ${MODEL} model_text)
file(WRITE ${OUT} "#pragma once\n// Generated from configs/sim.toml and configs/${MODEL_NAME}.\n"
  "namespace pihyst::ffctl::embedded {\n"
  "inline constexpr const char* sim_toml = R\"pihyst_embed(${sim_text})pihyst_embed\";\n"
  "inline constexpr const char* sim_model_path = \"${MODEL_NAME}\";\n"
  "inline constexpr const char* sim_model_toml = R\"pihyst_embed(${model_text})pihyst_embed\";\n"
  "}\n")
