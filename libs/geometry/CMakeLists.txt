# flatsight::geometry: camera model, calibration, image -> laser-plane mapping.
add_library(flatsight_geometry STATIC
  src/camera_model.cpp
  src/laser_lut.cpp
  src/calibration_file.cpp
  src/intrinsic_calibration.cpp
  src/laser_plane_calibration.cpp
)
add_library(flatsight::geometry ALIAS flatsight_geometry)
target_include_directories(flatsight_geometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_geometry
  PUBLIC opencv_core Eigen3::Eigen
  PRIVATE opencv_calib3d opencv_imgproc)
flatsight_set_warnings(flatsight_geometry)
