# DDS plumbing shared by the services and the operator verbs of the command line.
add_library(flatsight_dds STATIC
  src/participant.cpp
  src/topics.cpp
  src/health.cpp
  src/signals.cpp
  src/json.cpp
  src/topic_types.cpp
  src/recording_player.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/idl_texts.inc)
add_library(flatsight::dds ALIAS flatsight_dds)
target_include_directories(flatsight_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_dds
  PUBLIC flatsight::idl flatsight::common flatsight::recording fastrtps fastcdr nlohmann_json::nlohmann_json
         Threads::Threads)
flatsight_set_warnings(flatsight_dds)

# The IDL texts, embedded for the recordings' schemas (flatsight/dds/topic_types.hpp).
file(GLOB flatsight_idl_files ${PROJECT_SOURCE_DIR}/idl/*.idl)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/idl_texts.inc
  COMMAND ${CMAKE_COMMAND} -DIDL_DIR=${PROJECT_SOURCE_DIR}/idl
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/idl_texts.inc -P ${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake
  DEPENDS ${flatsight_idl_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake
  COMMENT "embedding idl/*.idl"
  VERBATIM)
target_include_directories(flatsight_dds PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
