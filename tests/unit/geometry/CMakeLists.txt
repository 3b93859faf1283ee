flatsight_add_test(NAME unit_geometry_camera_model SOURCES camera_model_test.cpp
                   LIBS flatsight::geometry opencv_calib3d)
flatsight_add_test(NAME unit_geometry_laser_lut SOURCES laser_lut_test.cpp LIBS flatsight::geometry)
flatsight_add_test(NAME unit_geometry_calibration_file SOURCES calibration_file_test.cpp
                   LIBS flatsight::geometry)

# The calibration-target renderer lives in libs/sim (flatsight::sim); until that target compiles
# it, the geometry tests that need it build the one source file themselves.
set(FLATSIGHT_CALIBRATION_TARGETS_SRC ${CMAKE_CURRENT_SOURCE_DIR}/../../../libs/sim/src/calibration_targets.cpp)
set(FLATSIGHT_CALIBRATION_TARGETS_INC ${CMAKE_CURRENT_SOURCE_DIR}/../../../libs/sim/include)
flatsight_add_test(NAME unit_geometry_calibration_targets
                   SOURCES calibration_targets_test.cpp ${FLATSIGHT_CALIBRATION_TARGETS_SRC}
                   LIBS flatsight::geometry opencv_imgproc opencv_calib3d opencv_imgcodecs)
target_include_directories(unit_geometry_calibration_targets PRIVATE ${FLATSIGHT_CALIBRATION_TARGETS_INC})
flatsight_add_test(NAME unit_geometry_intrinsic_calibration
                   SOURCES intrinsic_calibration_test.cpp ${FLATSIGHT_CALIBRATION_TARGETS_SRC}
                   LIBS flatsight::geometry opencv_imgproc opencv_calib3d opencv_imgcodecs)
target_include_directories(unit_geometry_intrinsic_calibration PRIVATE ${FLATSIGHT_CALIBRATION_TARGETS_INC})
flatsight_add_test(NAME unit_geometry_laser_plane_calibration
                   SOURCES laser_plane_calibration_test.cpp ${FLATSIGHT_CALIBRATION_TARGETS_SRC}
                   LIBS flatsight::geometry opencv_imgproc opencv_calib3d opencv_imgcodecs)
target_include_directories(unit_geometry_laser_plane_calibration PRIVATE ${FLATSIGHT_CALIBRATION_TARGETS_INC})
# Runs the real `flatsight calibrate` binary from FLATSIGHT_BIN_DIR on rendered images.
flatsight_add_test(NAME unit_geometry_calibrate_cli
                   SOURCES calibrate_cli_test.cpp ${FLATSIGHT_CALIBRATION_TARGETS_SRC}
                   LIBS flatsight::geometry opencv_imgproc opencv_calib3d opencv_imgcodecs
                        nlohmann_json::nlohmann_json)
target_include_directories(unit_geometry_calibrate_cli PRIVATE ${FLATSIGHT_CALIBRATION_TARGETS_INC})
