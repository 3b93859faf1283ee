flatsight_add_test(NAME unit_flatness_integration SOURCES integration_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_shape SOURCES shape_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_fibres SOURCES fibres_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_map SOURCES map_test.cpp LIBS flatsight::flatness)
