flatsight_add_test(NAME unit_flatness_integration SOURCES integration_test.cpp LIBS flatsight::flatness)
