# pihyst::identify_tool: `pihyst identify` from records already read (its options, the
# records' checks, the fit, the model file and the report), for the tool and the Python
# module. Its header includes the identify headers, hence a target of its own.
pihyst_add_library(identify_tool identify_model.cpp structure_search.cpp coupled_identify.cpp)
target_link_libraries(pihyst_identify_tool PUBLIC pihyst::io pihyst::identify PRIVATE pihyst::offline)
