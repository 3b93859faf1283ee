# The quantitative protocol (not a Google Benchmark: it measures accuracy, and reports JSON).
add_executable(bench_accuracy protocol.cpp)
target_link_libraries(bench_accuracy PRIVATE flatsight::pipeline_sim flatsight::common nlohmann_json::nlohmann_json Threads::Threads)
flatsight_set_warnings(bench_accuracy)
set_target_properties(bench_accuracy PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
