flatsight_add_test(NAME unit_sim_scenario SOURCES scenario_test.cpp LIBS flatsight::sim)
flatsight_add_test(NAME unit_sim_surface SOURCES surface_test.cpp LIBS flatsight::sim)
flatsight_add_test(NAME unit_sim_motion SOURCES motion_test.cpp LIBS flatsight::sim)
flatsight_add_test(NAME unit_sim_emulator SOURCES emulator_test.cpp LIBS flatsight::sim)
flatsight_add_test(NAME unit_sim_simulate_verb SOURCES simulate_verb_test.cpp
                   LIBS flatsight::sim flatsight::geometry opencv_imgcodecs)
flatsight_add_test(NAME unit_sim_stray SOURCES stray_test.cpp LIBS flatsight::sim opencv_core)
