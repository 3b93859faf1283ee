add_executable(flatsight
  main.cpp
  dds_options.cpp
  verb_topics.cpp
  verb_echo.cpp
  verb_health.cpp
  verb_flatness.cpp
  verb_integrate.cpp
  verb_map.cpp
  verb_extract.cpp
  verb_simulate.cpp
  verb_calibrate.cpp
  verb_chain.cpp)
target_include_directories(flatsight PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flatsight PRIVATE
  flatsight::dds
  flatsight::common
  CLI11::CLI11
  flatsight::stripe
  flatsight::geometry
  flatsight::flatness
  flatsight::sim
  flatsight::pipeline_sim
  flatsight::pipeline
  flatsight_integration_shell
  opencv_imgcodecs)
flatsight_set_warnings(flatsight)

install(TARGETS flatsight RUNTIME DESTINATION bin)
