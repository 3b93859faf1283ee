flatsight_add_bench(bench_stripe SOURCES stripe_bench.cpp LIBS flatsight::stripe flatsight::sim opencv_core)
target_compile_definitions(bench_stripe PRIVATE
  FLATSIGHT_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/deploy/scenarios")
