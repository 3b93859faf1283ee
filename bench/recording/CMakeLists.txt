# Encoders of zlib streams for recorded frames (zlib, libdeflate, ISA-L's igzip), side by side.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE IMPORTED_TARGET libdeflate)
if(LIBDEFLATE_FOUND)
  # ISA-L through the recorder's own encoder (libs/recording), the others directly.
  flatsight_add_bench(bench_frame_codec SOURCES frame_codec_bench.cpp
    LIBS flatsight::sim flatsight::recording opencv_core ZLIB::ZLIB PkgConfig::LIBDEFLATE)
  target_compile_definitions(bench_frame_codec PRIVATE
    FLATSIGHT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/deploy/scenarios")
else()
  message(STATUS "bench/recording: libdeflate-dev is needed for bench_frame_codec; skipped")
endif()

# Recording alone: frames published at rising rates into a real flatsight-recorder process.
if(TARGET flatsight_test_support)
  flatsight_add_bench(bench_recorder SOURCES recorder_bench.cpp
    LIBS flatsight::dds flatsight::recording flatsight::sim opencv_core flatsight_test_support
         CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_recorder PRIVATE
    FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}"
    FLATSIGHT_BIN_DIR_DEFAULT="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(bench_recorder flatsight-recorder)
endif()

# Playback at rate max: RecordingPlayer reading, decoding and publishing emulator frames over DDS.
if(TARGET flatsight_test_support)
  flatsight_add_bench(bench_playback SOURCES playback_bench.cpp
    LIBS flatsight::dds flatsight::recording flatsight::sim opencv_core flatsight_test_support
         CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_playback PRIVATE FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
endif()

# SIGKILL a real flatsight-recorder at random moments of a recording; check and recover each file.
if(TARGET flatsight_test_support)
  flatsight_add_bench(bench_recorder_kill SOURCES recorder_kill_bench.cpp
    LIBS flatsight::dds flatsight::recording flatsight::sim opencv_core flatsight_test_support
         CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_recorder_kill PRIVATE
    FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}"
    FLATSIGHT_BIN_DIR_DEFAULT="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(bench_recorder_kill flatsight-recorder flatsight)
endif()
