# The measurement chain as the services and the offline tools run it: one frame -> strip profile
# (extraction + laser-plane mapping + edge tracking), strip profiles + speed -> flatness profiles
# and strip maps (fibres, head/tail, integration). Pure: no DDS.
add_library(flatsight_pipeline STATIC
  src/frame_processor.cpp
  src/integration_settings.cpp
  src/strip_integrator.cpp)
add_library(flatsight::pipeline ALIAS flatsight_pipeline)
target_include_directories(flatsight_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_pipeline
  PUBLIC flatsight::stripe flatsight::geometry flatsight::flatness flatsight::common opencv_core)
flatsight_set_warnings(flatsight_pipeline)

# The chain on the strip emulator, compared with its truth (flatsight chain, accuracy bench, tests).
add_library(flatsight_pipeline_sim STATIC src/emulated_run.cpp)
add_library(flatsight::pipeline_sim ALIAS flatsight_pipeline_sim)
target_link_libraries(flatsight_pipeline_sim PUBLIC flatsight::pipeline flatsight::sim)
flatsight_set_warnings(flatsight_pipeline_sim)
