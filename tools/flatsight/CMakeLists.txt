# What the recording verbs and the reader's fuzzer share (summaries, checks, emulated recordings).
add_library(flatsight_recording_tools STATIC recording_file.cpp emulated_recording.cpp)
target_include_directories(flatsight_recording_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flatsight_recording_tools
  PUBLIC flatsight::recording flatsight::dds flatsight::sim nlohmann_json::nlohmann_json
  PRIVATE flatsight::geometry)
target_compile_definitions(flatsight_recording_tools PRIVATE FLATSIGHT_VERSION="${PROJECT_VERSION}")
flatsight_set_warnings(flatsight_recording_tools)

# The extraction service's stage for the off-line tools; its own target so that the service's
# include directory (its mapping.hpp) stays out of the command line's, which has integration's.
add_library(flatsight_frame_stage STATIC frame_stage.cpp)
target_include_directories(flatsight_frame_stage PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flatsight_frame_stage PUBLIC flatsight::idl opencv_core
  PRIVATE flatsight_extraction_shell flatsight::geometry flatsight::stripe)
flatsight_set_warnings(flatsight_frame_stage)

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
  verb_chain.cpp
  verb_record.cpp
  verb_recording.cpp
  verb_replay.cpp
  verb_diff.cpp
  verb_archive.cpp)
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
  flatsight_recording_tools
  flatsight_frame_stage
  flatsight::hmi_bridge_archive
  opencv_imgcodecs)
target_compile_definitions(flatsight PRIVATE FLATSIGHT_VERSION="${PROJECT_VERSION}")
flatsight_set_warnings(flatsight)

install(TARGETS flatsight RUNTIME DESTINATION bin)
