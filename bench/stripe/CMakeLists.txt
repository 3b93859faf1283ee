flatsight_add_bench(bench_stripe SOURCES stripe_bench.cpp LIBS flatsight::stripe flatsight::sim opencv_core)
target_compile_definitions(bench_stripe PRIVATE
  FLATSIGHT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/deploy/scenarios")
# Not a Google Benchmark: a plain tool that writes JSON (the stray-light evaluation).
add_executable(bench_stripe_stray stray_eval.cpp)
target_link_libraries(bench_stripe_stray PRIVATE flatsight::stripe flatsight::sim opencv_core opencv_imgcodecs)
flatsight_set_warnings(bench_stripe_stray)
set_target_properties(bench_stripe_stray PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
target_compile_definitions(bench_stripe_stray PRIVATE
  FLATSIGHT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/deploy/scenarios")
