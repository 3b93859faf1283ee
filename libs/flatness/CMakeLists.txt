# libs/flatness: fibres, eq. (9) integration, I-units, steepness, shape, flatness maps.
add_library(flatsight_flatness STATIC
  src/fibres.cpp
  src/integration.cpp
  src/map.cpp
  src/profile.cpp
  src/shape.cpp)
add_library(flatsight::flatness ALIAS flatsight_flatness)
target_include_directories(flatsight_flatness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_flatness PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)
flatsight_set_warnings(flatsight_flatness)
