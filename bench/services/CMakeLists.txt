# End-to-end load runs of the services as their own processes (one timed run each, JSON out; not
# Google Benchmark). They start the services through the system tests' process support.
if(TARGET flatsight_test_support)
  flatsight_add_bench(bench_extraction_service SOURCES extraction_service_bench.cpp
    LIBS flatsight::acquisition flatsight::dds flatsight::pipeline_sim flatsight::geometry flatsight::stripe
         flatsight::sim flatsight_test_support CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_extraction_service PRIVATE
    FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}"
    FLATSIGHT_BIN_DIR_DEFAULT="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(bench_extraction_service flatsight-extraction)

  # The chain (extraction and integration as their own processes) at rising rates, and the soak.
  flatsight_add_bench(bench_chain SOURCES chain_bench.cpp
    LIBS flatsight::acquisition flatsight::dds flatsight::pipeline_sim flatsight::geometry flatsight::stripe
         flatsight::sim flatsight_test_support CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_chain PRIVATE
    FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}"
    FLATSIGHT_BIN_DIR_DEFAULT="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(bench_chain flatsight-extraction flatsight-integration flatsight-recorder flatsight)

  # The PLC bridge in server mode, fed profiles over DDS and read over Modbus TCP on loopback.
  flatsight_add_bench(bench_hmi_bridge SOURCES hmi_bridge_bench.cpp
    LIBS flatsight::dds flatsight_test_support PkgConfig::MODBUS CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_hmi_bridge PRIVATE
    FLATSIGHT_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}"
    FLATSIGHT_BIN_DIR_DEFAULT="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(bench_hmi_bridge flatsight-hmi-bridge)
else()
  message(STATUS "bench/services: needs the tests' process support (FLATSIGHT_BUILD_TESTS=ON); skipped")
endif()
