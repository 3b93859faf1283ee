# Encoders of zlib streams for recorded frames (zlib, libdeflate, ISA-L's igzip), side by side.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE IMPORTED_TARGET libdeflate)
pkg_check_modules(ISAL IMPORTED_TARGET libisal)
if(LIBDEFLATE_FOUND AND ISAL_FOUND)
  flatsight_add_bench(bench_frame_codec SOURCES frame_codec_bench.cpp
    LIBS flatsight::sim opencv_core ZLIB::ZLIB PkgConfig::LIBDEFLATE PkgConfig::ISAL)
  target_compile_definitions(bench_frame_codec PRIVATE
    FLATSIGHT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/deploy/scenarios")
else()
  message(STATUS "bench/recording: libdeflate-dev and libisal-dev are needed for bench_frame_codec; skipped")
endif()
