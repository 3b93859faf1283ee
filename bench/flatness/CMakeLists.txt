flatsight_add_bench(bench_flatness SOURCES flatness_bench.cpp LIBS flatsight::flatness)
