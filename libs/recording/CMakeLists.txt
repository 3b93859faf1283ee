# Recordings in MCAP (https://mcap.dev/spec): writer, validating reader, recovery of damaged files.
# Pure: std, zlib and ISA-L (CRC32, the frames' zlib-stream encoder and decoder) only.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ISAL REQUIRED IMPORTED_TARGET GLOBAL libisal)
add_library(flatsight_recording STATIC
  src/mcap_format.cpp
  src/mcap_writer.cpp
  src/mcap_reader.cpp
  src/recover.cpp
  src/frame_codec.cpp)
add_library(flatsight::recording ALIAS flatsight_recording)
target_include_directories(flatsight_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flatsight_recording PRIVATE ZLIB::ZLIB PkgConfig::ISAL)
target_compile_definitions(flatsight_recording PRIVATE FLATSIGHT_VERSION="${PROJECT_VERSION}")
flatsight_set_warnings(flatsight_recording)
