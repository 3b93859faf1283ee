# DDS plumbing shared by the services and the operator verbs of the command line.
add_library(flatsight_dds STATIC
  src/participant.cpp
  src/topics.cpp
  src/health.cpp
  src/signals.cpp
  src/json.cpp)
add_library(flatsight::dds ALIAS flatsight_dds)
target_include_directories(flatsight_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_dds
  PUBLIC flatsight::idl flatsight::common fastrtps fastcdr nlohmann_json::nlohmann_json Threads::Threads)
flatsight_set_warnings(flatsight_dds)
