flatsight_add_test(NAME unit_flatness_integration SOURCES integration_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_shape SOURCES shape_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_fibres SOURCES fibres_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_map SOURCES map_test.cpp LIBS flatsight::flatness)
flatsight_add_test(NAME unit_flatness_builds SOURCES builds_test.cpp LIBS flatsight::flatness)
# The passes of compute_profile and analyse_shape, each on small hand-made windows and profiles;
# their headers are the library's own (libs/flatness/src), not its public interface.
flatsight_add_test(NAME unit_flatness_profile_passes
  SOURCES profile_rows_test.cpp profile_rigid_false_test.cpp profile_eq9_test.cpp
  LIBS flatsight::flatness)
target_include_directories(unit_flatness_profile_passes PRIVATE ${PROJECT_SOURCE_DIR}/libs/flatness/src)
flatsight_add_test(NAME unit_flatness_shape_passes SOURCES shape_passes_test.cpp LIBS flatsight::flatness)
target_include_directories(unit_flatness_shape_passes PRIVATE ${PROJECT_SOURCE_DIR}/libs/flatness/src)
