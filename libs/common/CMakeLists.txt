add_library(flatsight_common STATIC
  src/config.cpp
  src/latency_stats.cpp
  src/clock.cpp)
add_library(flatsight::common ALIAS flatsight_common)
target_include_directories(flatsight_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_common PUBLIC yaml-cpp Threads::Threads)
flatsight_set_warnings(flatsight_common)
