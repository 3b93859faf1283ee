flatsight_add_bench(bench_geometry SOURCES lut_bench.cpp LIBS flatsight::geometry)
