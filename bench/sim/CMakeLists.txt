flatsight_add_bench(bench_sim SOURCES render_bench.cpp LIBS flatsight::sim opencv_core)
