# pihyst::tools: what the pihyst command-line tool computes from a model file: feed-forward
# plans, running a model forward, a model's conditioning (info), validation on records, the
# run's sample period.
pihyst_add_library(tools plan.cpp simulate.cpp model_info.cpp validate.cpp run_period.cpp)
target_link_libraries(pihyst_tools PUBLIC pihyst::io PRIVATE pihyst::offline)
