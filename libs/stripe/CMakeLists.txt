add_library(flatsight_stripe STATIC
  src/akima.cpp
  src/baselines.cpp
  src/config.cpp
  src/evaluation.cpp
  src/extractor.cpp
  src/linking.cpp
  src/overlay.cpp
  src/params.cpp
  src/tracker.cpp
)
add_library(flatsight::stripe ALIAS flatsight_stripe)
target_include_directories(flatsight_stripe PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_stripe
  PUBLIC opencv_core
  PRIVATE opencv_imgproc yaml-cpp)
flatsight_set_warnings(flatsight_stripe)
# The per-column peak evaluation and the area scan are the per-frame hot loops.
set_source_files_properties(src/extractor.cpp PROPERTIES COMPILE_OPTIONS "-O3")
