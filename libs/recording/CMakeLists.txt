# Recordings in MCAP (https://mcap.dev/spec): writer, validating reader, recovery of damaged files.
# Pure: std and zlib (CRC32) only.
add_library(flatsight_recording STATIC
  src/mcap_format.cpp
  src/mcap_writer.cpp
  src/mcap_reader.cpp
  src/recover.cpp)
add_library(flatsight::recording ALIAS flatsight_recording)
target_include_directories(flatsight_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_recording PRIVATE ZLIB::ZLIB)
target_compile_definitions(flatsight_recording PRIVATE FLATSIGHT_VERSION="${PROJECT_VERSION}")
flatsight_set_warnings(flatsight_recording)
