flatsight_add_test(NAME unit_geometry_camera_model SOURCES camera_model_test.cpp
                   LIBS flatsight::geometry opencv_calib3d)
flatsight_add_test(NAME unit_geometry_laser_lut SOURCES laser_lut_test.cpp LIBS flatsight::geometry)
flatsight_add_test(NAME unit_geometry_calibration_file SOURCES calibration_file_test.cpp
                   LIBS flatsight::geometry)
