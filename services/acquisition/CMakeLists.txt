# The acquisition service: camera and speed sources, frame rate following speed, DDS shell.
find_package(PkgConfig REQUIRED)
set(FLATSIGHT_ACQ_ARAVIS OFF)
if(FLATSIGHT_WITH_ARAVIS)
  pkg_check_modules(ARAVIS IMPORTED_TARGET aravis-0.8)
  if(ARAVIS_FOUND)
    set(FLATSIGHT_ACQ_ARAVIS ON)
  else()
    message(WARNING "aravis-0.8 not found: flatsight-acquisition is built without GigE Vision cameras")
  endif()
endif()

# The testable parts: sources, mapping, rate control, config and the service with injected outputs.
add_library(flatsight_acquisition STATIC
  src/rate_control.cpp
  src/frame_mapping.cpp
  src/config.cpp
  src/emulator_sources.cpp
  src/aravis_camera.cpp
  src/video_camera.cpp
  src/modbus_speed.cpp
  src/sources.cpp
  src/recording_sources.cpp
  src/service.cpp)
add_library(flatsight::acquisition ALIAS flatsight_acquisition)
target_include_directories(flatsight_acquisition PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_acquisition
  PUBLIC flatsight::dds flatsight::sim flatsight::common opencv_core
  PRIVATE opencv_imgproc opencv_videoio PkgConfig::MODBUS Threads::Threads flatsight::recording)
if(FLATSIGHT_ACQ_ARAVIS)
  target_link_libraries(flatsight_acquisition PRIVATE PkgConfig::ARAVIS)
  target_compile_definitions(flatsight_acquisition PRIVATE FLATSIGHT_HAVE_ARAVIS=1)
endif()
flatsight_set_warnings(flatsight_acquisition)

add_executable(flatsight-acquisition src/main.cpp)
target_link_libraries(flatsight-acquisition PRIVATE flatsight::acquisition CLI11::CLI11)
flatsight_set_warnings(flatsight-acquisition)

# `cmake --install build` puts the service in <prefix>/bin (deploy/systemd/ expects /usr/local/bin).
install(TARGETS flatsight-acquisition RUNTIME DESTINATION bin)
