# flatsight::sim: the strip emulator (surfaces with defects, camera images, ground truth).
add_library(flatsight_sim STATIC
  src/scenario.cpp
  src/surface.cpp
  src/motion.cpp
  src/emulator.cpp
  src/render_kernels.cpp
  src/calibration_targets.cpp
  src/evaluation_split.cpp
)
add_library(flatsight::sim ALIAS flatsight_sim)
target_include_directories(flatsight_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_sim
  PUBLIC flatsight::geometry opencv_core
  PRIVATE yaml-cpp opencv_imgproc opencv_calib3d)
# The per-pixel passes are the only loops over whole frames: let the compiler vectorise them.
set_source_files_properties(src/render_kernels.cpp PROPERTIES COMPILE_OPTIONS "-O3")
flatsight_set_warnings(flatsight_sim)
